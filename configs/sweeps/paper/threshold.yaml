# Ablation: τ at the paper's scale (configs/avs/paper.yaml: ShapeNet NUM-inst, 3 seeds, the radiance
# field on CUDA), one Slurm array job per cell through submitit. Set the partition for your cluster in
# configs/sweeps/include/slurm_gpu.yaml.
#   python -m pun_lightning sweep run --config configs/sweeps/paper/threshold.yaml
include: ../include/slurm_gpu.yaml  # the Slurm executor of the GPU tier
name: paper-threshold
out_dir: runs/sweeps/paper-threshold
evaluate: configs/avs/paper.yaml
fixed:
  evaluate.methods: [pun]
grid:
  evaluate.policy.threshold: [0.0, 0.05, 0.1, 0.2, 0.3, 0.5]
reference: {evaluate.policy.threshold: 0.1}
executor: {parameters: {slurm_array_parallelism: 6}}  # six thresholds, six tasks at a time
