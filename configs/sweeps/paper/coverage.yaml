# Beyond the paper, at its scale: PUN with a coverage term of weight λ (λ = 0 is plain PUN), on
# configs/avs/paper.yaml's suites and seeds. Set the partition for your cluster.
#   python -m pun_lightning sweep run --config configs/sweeps/paper/coverage.yaml
name: paper-coverage
out_dir: runs/sweeps/paper-coverage
evaluate: configs/avs/paper.yaml
fixed:
  evaluate.methods: [pun]
grid:
  evaluate.policy.coverage_weight: [0.0, 0.25, 0.5, 1.0, 2.0]
reference: {evaluate.policy.coverage_weight: 0.0}
executor:
  name: slurm
  parameters:
    slurm_partition: gpu  # your cluster's
    timeout_min: 720
    gpus_per_node: 1
    cpus_per_task: 8
    mem_gb: 64
    slurm_array_parallelism: 8
