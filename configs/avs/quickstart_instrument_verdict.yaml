# The verdict again, on the new instrument (studies/instrument/README.md): does PUN choose better views than a
# well-placed lattice when the instrument can tell sets apart? Every test object (NUM-inst, 14) and held-out
# object (NUM-cat, 16), seeds 0-2, scored at 5, 10 and 20 views on the reference's 40 poses and on the
# held-out grid of 48 (psnr_holdout), with the masked PSNRs:
#   - the field trains on 32-sample images (field_samples) and converges (600 steps, the rate decayed to 0.03);
#   - the candidates of every step are fresh, and only the chosen views are rendered (candidates: rendered);
#   - no method takes a view it holds (distinct_views, the default);
#   - all-eval trains on the 40 poses rendered like any chosen view, not on the cleaner ground truth.
# The first verdict (configs/avs/quickstart_verdict.yaml, studies/verdict) stays as it was.
#   python -m pun_lightning evaluate --config configs/avs/quickstart_instrument_verdict.yaml
# About 78 fits an object at 10-30 s each on 2 CPU cores (10 CPU-hours or more for the 30 objects); it resumes
# where it stopped (resume: the finished cells are in runs/avs/quickstart_instrument_verdict/<suite>/cells/).
# `--max_objects N` runs the first N objects of each suite (one category at a time), and
# `--executor '{name: local, workers: 2, threads: 1}'` two cells at a time.
out_dir: runs/avs/quickstart_instrument_verdict
# The model: the quickstart fit with a training order that changes every epoch (docs/training.md), kept with the
# study once it is fitted and exported (studies/instrument/README.md, "The verdict's model"). Your own fit:
# --ckpt 'runs/quickstart/**/checkpoints/last.ckpt' with another --out_dir.
ckpt: studies/instrument/upnet.ckpt
suites:
  num-inst: {banks: data/banks/quickstart-test-instrument, bank_config: configs/bank/quickstart_test_instrument.yaml}
  num-cat: {banks: data/banks/quickstart-heldout-instrument,
            bank_config: configs/bank/quickstart_heldout_instrument.yaml}
candidates: rendered
holdout_views: 48
methods: [pun, pun-polar, pun-oracle, uniform, uniform-budget, farthest, random,
          fibonacci-ref, fibonacci-ref@r2.732, all-eval, uniform-rotation]
seeds: [0, 1, 2]
seeds_per_method:  # the methods that draw nothing run once; 8 rotations of the lattice bound the headroom
  fibonacci-ref: [0]
  fibonacci-ref@r2.732: [0]
  all-eval: [0]
  uniform-rotation: [0, 1, 2, 3, 4, 5, 6, 7]
score_at: [5, 10, 20]
score_at_per_method: {uniform-rotation: [20]}
resume: true
backbone: radiance-field
# the new instrument's field (benchmarks/instrument.py, NEW)
radiance_field: {resolution: 96, hull_resolution: 96, sh_degree: 1, sh_step: 0.2, iterations: 600, lr_final: 0.03}
