# Ablation: the number of anchors, nside 1 / 2 / 3 (12 / 48 / 108), 3 training seeds each, CPU tier:
# one dataset of 4 instances per category labelled at all three nsides, 3-epoch fits, PUN on 2
# validation objects. nside and num_anchors change together (zip).
#   python -m pun_lightning sweep run --config configs/sweeps/anchors.yaml
name: anchors
out_dir: runs/sweeps/anchors
fit: configs/quickstart.yaml
evaluate: configs/avs/quickstart_rf.yaml
test_after_fit: true
fixed:
  generate.nsides: [1, 2, 3]
  generate.objects.instances_per_category: 4
  fit.trainer.max_epochs: 3
  evaluate.methods: [pun]
  evaluate.score_at: [20]
  evaluate.max_objects: 2
zip:
  - fit.data.nside: [1, 2, 3]
    fit.model.num_anchors: [12, 48, 108]
grid:
  fit.seed_everything: [0, 1, 2]
reference: {fit.data.nside: 2, fit.model.num_anchors: 48}
executor: {name: local, workers: 1}
