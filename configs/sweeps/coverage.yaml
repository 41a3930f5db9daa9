# Beyond the paper: PUN with a coverage term, score + λ · (angle to the nearest past view), both
# min-max normalised over the kept candidates (pun_lightning.avs.policy); λ = 0 is plain PUN. CPU tier.
#   python -m pun_lightning sweep run --config configs/sweeps/coverage.yaml
name: coverage
out_dir: runs/sweeps/coverage
evaluate: configs/avs/quickstart_rf.yaml
fixed:
  evaluate.methods: [pun]
  evaluate.score_at: [10, 20]
  evaluate.max_objects: 4
grid:
  evaluate.policy.coverage_weight: [0.0, 0.25, 0.5, 1.0, 2.0]
reference: {evaluate.policy.coverage_weight: 0.0}
executor: {name: local, workers: 1}
