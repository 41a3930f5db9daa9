# Ablation: the number of anchors, nside 1 / 2 / 3 (12 / 48 / 108), at the paper's scale: the NUM
# dataset of configs/data/paper.yaml stores all three, so one dataset serves every model
# (configs/upnet_paper.yaml, 3 training seeds each), evaluated on configs/avs/paper.yaml's suites.
#   python -m pun_lightning sweep run --config configs/sweeps/paper/anchors.yaml
name: paper-anchors
out_dir: runs/sweeps/paper-anchors
fit: configs/upnet_paper.yaml
evaluate: configs/avs/paper.yaml
test_after_fit: true
fixed:
  evaluate.methods: [pun]
zip:
  - fit.data.nside: [1, 2, 3]
    fit.model.num_anchors: [12, 48, 108]
grid:
  fit.seed_everything: [0, 1, 2]
reference: {fit.data.nside: 2, fit.model.num_anchors: 48}
executor:
  name: slurm
  parameters:
    slurm_partition: gpu  # your cluster's
    timeout_min: 720
    gpus_per_node: 1
    cpus_per_task: 8
    mem_gb: 64
    slurm_array_parallelism: 8
