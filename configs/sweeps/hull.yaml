# The radiance field's visual hull on thin parts (studies/backbones/README.md): the mask level
# that carves a voxel (hull_alpha 0.5, the default; 0.25; 0.1) and no hull at all, for uniform's
# views and for the 40 evaluation views (all-eval), on 2 validation objects whose evaluation views
# have 64-sample ground truth, as the protocol's test banks do (smooth partial alpha on thin parts;
# at 4 samples alpha takes only the values k/4). No model is needed. A measurement for a later
# default, not a change of it. CPU tier.
#   python -m pun_lightning sweep run --config configs/sweeps/hull.yaml
# Results and their time: docs/ablations.md.
name: hull
out_dir: runs/sweeps/hull
evaluate: configs/avs/quickstart_rf.yaml
fixed:
  evaluate.banks: data/banks/quickstart-val64
  evaluate.bank_config: configs/bank/quickstart_val64.yaml
  evaluate.methods: [uniform, all-eval]
  evaluate.score_at: [10, 20]
  evaluate.max_objects: 2  # the val64 banks hold 2 objects (configs/bank/quickstart_val64.yaml)
zip:
  - evaluate.radiance_field.hull: [true, true, true, false]
    evaluate.radiance_field.hull_alpha: [0.5, 0.25, 0.1, 0.5]
reference: {evaluate.radiance_field.hull: true, evaluate.radiance_field.hull_alpha: 0.5, method: uniform}
executor: {name: local, workers: 1}  # 2 cores: one cell at a time uses both
