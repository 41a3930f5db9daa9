# Ablation: the policy's filter × aggregation (the seven rows of the paper's Tab. S3) at the paper's
# scale (configs/avs/paper.yaml: ShapeNet NUM-inst and NUM-cat, 3 selection seeds, the radiance field on
# CUDA), one Slurm array task per cell through submitit (configs/sweeps/include/slurm_gpu.yaml: set the
# partition for your cluster there).
#   python -m pun_lightning sweep run --config configs/sweeps/paper/policy.yaml
include: ../include/slurm_gpu.yaml  # the Slurm executor of the GPU tier
name: paper-policy
out_dir: runs/sweeps/paper-policy
evaluate: configs/avs/paper.yaml
fixed:
  evaluate.methods: [pun]
zip:
  - evaluate.policy.filter: [small, disable, top-k, single, small, small, small]
    evaluate.policy.aggregation: [all, all, all, all, last, diff, add]
reference: {evaluate.policy.filter: small, evaluate.policy.aggregation: all}
