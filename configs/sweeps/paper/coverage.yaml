# Beyond the paper, at its scale: PUN with a coverage term of weight λ (λ = 0 is plain PUN), on
# configs/avs/paper.yaml's suites and seeds. Set the partition for your cluster in
# configs/sweeps/include/slurm_gpu.yaml.
#   python -m pun_lightning sweep run --config configs/sweeps/paper/coverage.yaml
include: ../include/slurm_gpu.yaml  # the Slurm executor of the GPU tier
name: paper-coverage
out_dir: runs/sweeps/paper-coverage
evaluate: configs/avs/paper.yaml
fixed:
  evaluate.methods: [pun]
grid:
  evaluate.policy.coverage_weight: [0.0, 0.25, 0.5, 1.0, 2.0]
reference: {evaluate.policy.coverage_weight: 0.0}
