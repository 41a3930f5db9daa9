# Does PUN choose better views? The protocol with the power to answer, on the quickstart data: every
# object of the test split (NUM-inst, 14) and of the held-out categories (NUM-cat, 16), seeds 0-2, scores
# at 5, 10 and 20 views, PUN with both candidate samplers, its oracle, this project's baselines and the
# reference code's own baselines at its radius 2 and at the evaluation views' 2.732 (docs/PROTOCOL.md,
# pun_lightning/avs/plans.py). With the kept model below (no fit needed):
#   python -m pun_lightning evaluate --config configs/avs/quickstart_verdict.yaml
# It takes some 70 CPU-hours (a cell, three fits, 1-10 min at one thread; about 45 cells an object); it
# resumes where it stopped (resume: the finished cells are in runs/avs/quickstart_verdict/<suite>/cells/),
# so run the same command again after a kill. `--max_objects N` runs the first N objects of each suite
# (one category at a time), and `--methods '[pun, uniform]' --seeds '[0]'` a few of the methods (their
# per-method keys below still apply): smaller runs that the full one continues (studies/verdict/README.md gives the
# order used). The report: runs/avs/quickstart_verdict/protocol.md (`--scored_only true` writes it from the
# finished cells and prices the rest), and `python studies/verdict/report.py`
# for the tables and figures (studies/verdict/README.md).
out_dir: runs/avs/quickstart_verdict
# The verdict's model, kept with the result: the weights of the quickstart fit (configs/quickstart.yaml,
# 15 epochs) that every PUN cell read, exported from its last.ckpt (studies/verdict/README.md, "The verdict's model").
# Your own fit instead: --ckpt 'runs/quickstart/**/checkpoints/last.ckpt' with another --out_dir (resume
# refuses the PUN cells of other weights, naming checkpoint_sha256).
ckpt: studies/verdict/upnet.ckpt
# The rule these cells were scored under: a bank view already chosen could be offered and chosen again
# (pun-oracle held 17.8 distinct views of 20 on average). evaluate's default (true) offers it no more.
distinct_views: false
suites:
  num-inst: {banks: data/banks/quickstart-test, bank_config: configs/bank/quickstart_test.yaml}
  num-cat: {banks: data/banks/quickstart-heldout, bank_config: configs/bank/quickstart_heldout.yaml}
methods: [pun, pun-polar, pun-oracle, uniform, uniform-budget, farthest, random,
          random-ref, tammes-ref, tammes-ref-continuous, fibonacci-ref,
          random-ref@r2.732, tammes-ref@r2.732, tammes-ref-continuous@r2.732, fibonacci-ref@r2.732,
          all-eval, uniform-rotation, wd, activenerf, nvf]
seeds: [0, 1, 2]
seeds_per_method:  # the methods that draw nothing run once; 8 rotations of the lattice bound the headroom
  tammes-ref: [0]
  tammes-ref-continuous: [0]
  fibonacci-ref: [0]
  tammes-ref@r2.732: [0]
  tammes-ref-continuous@r2.732: [0]
  fibonacci-ref@r2.732: [0]
  all-eval: [0]
  uniform-rotation: [0, 1, 2, 3, 4, 5, 6, 7]
  wd: [0]
  activenerf: [0]
  nvf: [0]
max_objects_per_method: {wd: 3, activenerf: 3, nvf: 3}  # minutes an object on 2 cores
score_at: [5, 10, 20]
score_at_per_method: {uniform-rotation: [20]}
resume: true
backbone: radiance-field
# The scorer's settings chosen on the validation objects (studies/scorer_settings/README.md) when the
# verdict began. Kept: every cell records them and resume refuses a cell scored otherwise, so the protocol's
# later choice (quickstart_protocol.yaml: coarse_fraction 0.6, 0.76-0.78× the time) would restart 1,278 cells.
radiance_field: {resolution: 96, hull_resolution: 96, sh_degree: 1, sh_step: 0.05}
