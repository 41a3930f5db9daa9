# Ablation: the small filter's threshold τ (the paper's Tab. S3 "threshold" rows), CPU tier.
# The quickstart model on 4 validation objects, PUN only, each selection scored with a radiance field
# trained from scratch at 10 and 20 views (configs/avs/quickstart_rf.yaml).
#   python -m pun_lightning fit --config configs/quickstart.yaml          # first (the model)
#   python -m pun_lightning sweep run --config configs/sweeps/threshold.yaml
# Results and their time: docs/ablations.md. GPU tier: configs/sweeps/paper/threshold.yaml.
name: threshold
out_dir: runs/sweeps/threshold
evaluate: configs/avs/quickstart_rf.yaml
fixed:
  evaluate.methods: [pun]
  evaluate.score_at: [10, 20]
  evaluate.max_objects: 4
grid:
  evaluate.policy.threshold: [0.0, 0.05, 0.1, 0.2, 0.3, 0.5]
reference: {evaluate.policy.threshold: 0.1}
executor: {name: local, workers: 1}  # 2 cores: one cell at a time uses both
