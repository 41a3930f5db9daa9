# Ablation: the number of anchors, nside 1 / 2 / 3 (12 / 48 / 108), 3 training seeds each, CPU tier:
# one dataset of 4 instances per category labelled at all three nsides from 4 input views per object
# (every 12th canonical anchor, one per latitude band: 0, 12, 24, 36), 3-epoch fits, PUN on 2
# validation objects. model.num_anchors follows data.nside. Four input views, not the
# quickstart's eight, keep the CPU tier under 30 min: the labels cost one render per input view and
# anchor (12 + 48 + 108 = 168 per view; 8 views took 17 min 52 s of a 31 min run, measured 2026-12-17).
#   python -m pun_lightning sweep run --config configs/sweeps/anchors.yaml
name: anchors
out_dir: runs/sweeps/anchors
fit: configs/quickstart.yaml
evaluate: configs/avs/quickstart_rf.yaml
test_after_fit: true
fixed:
  generate.nsides: [1, 2, 3]
  generate.objects.instances_per_category: 4
  generate.input_views: [0, 12, 24, 36]
  fit.trainer.max_epochs: 3
  evaluate.methods: [pun]
  evaluate.score_at: [20]
  evaluate.max_objects: 2
grid:
  fit.seed_everything: [0, 1, 2]
  fit.data.nside: [1, 2, 3]  # 12 / 48 / 108 anchors: model.num_anchors follows data.nside (a link)
reference: {fit.data.nside: 2}
executor: {name: local, workers: 1}
