# Ablation: τ at the paper's scale (configs/avs/paper.yaml: ShapeNet NUM-inst, 3 seeds, the radiance
# field on CUDA), one Slurm array job per cell through submitit. Set the partition for your cluster.
#   python -m pun_lightning sweep run --config configs/sweeps/paper/threshold.yaml
name: paper-threshold
out_dir: runs/sweeps/paper-threshold
evaluate: configs/avs/paper.yaml
fixed:
  evaluate.methods: [pun]
grid:
  evaluate.policy.threshold: [0.0, 0.05, 0.1, 0.2, 0.3, 0.5]
reference: {evaluate.policy.threshold: 0.1}
executor:
  name: slurm
  parameters:
    slurm_partition: gpu  # your cluster's
    timeout_min: 720
    gpus_per_node: 1
    cpus_per_task: 8
    mem_gb: 64
    slurm_array_parallelism: 6
