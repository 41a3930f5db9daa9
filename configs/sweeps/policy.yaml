# Ablation: the policy's filter × aggregation, the seven rows of the paper's Tab. S3, CPU tier.
# Same objects and backbone as threshold.yaml (4 validation objects, radiance field at 10 and 20 views).
#   python -m pun_lightning sweep run --config configs/sweeps/policy.yaml
name: policy
out_dir: runs/sweeps/policy
evaluate: configs/avs/quickstart_rf.yaml
fixed:
  evaluate.methods: [pun]
  evaluate.score_at: [10, 20]
  evaluate.max_objects: 4
zip:  # filter and aggregation change together: the paper's rows, not the whole 4 × 4 cross
  - evaluate.policy.filter: [small, disable, top-k, single, small, small, small]
    evaluate.policy.aggregation: [all, all, all, all, last, diff, add]
reference: {evaluate.policy.filter: small, evaluate.policy.aggregation: all}
executor: {name: local, workers: 1}
