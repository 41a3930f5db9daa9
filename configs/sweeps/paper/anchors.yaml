# Ablation: the number of anchors, nside 1 / 2 / 3 (12 / 48 / 108), at the paper's scale: the NUM
# dataset of configs/data/paper.yaml stores all three, so one dataset serves every model
# (configs/upnet_paper.yaml, 3 training seeds each), evaluated on configs/avs/paper.yaml's suites.
#   python -m pun_lightning sweep run --config configs/sweeps/paper/anchors.yaml
include: ../include/slurm_gpu.yaml  # the Slurm executor of the GPU tier
name: paper-anchors
out_dir: runs/sweeps/paper-anchors
fit: configs/upnet_paper.yaml
evaluate: configs/avs/paper.yaml
test_after_fit: true
fixed:
  evaluate.methods: [pun]
grid:
  fit.seed_everything: [0, 1, 2]
  fit.data.nside: [1, 2, 3]  # 12 / 48 / 108 anchors: model.num_anchors follows data.nside (a link)
reference: {fit.data.nside: 2}
