# Uniform views at 2 / 5 / 10 / 20 and the upper bound at 40, per reconstruction backbone, on 2
# validation objects with 64-sample ground truth. No model is needed. Each cell's curve:
# cells/<hash>/evaluate/{table.md,scores.csv,metric_vs_views.png}. CPU tier.
#   python -m pun_lightning sweep run --config configs/sweeps/backbones.yaml
name: backbones
out_dir: runs/sweeps/backbones
evaluate: configs/avs/quickstart_rf.yaml
fixed:
  evaluate.banks: data/banks/quickstart-val64
  evaluate.bank_config: configs/bank/quickstart_val64.yaml
  evaluate.methods: [uniform, all-eval]
  evaluate.score_at: [2, 5, 10, 20]
  evaluate.max_objects: 2
grid:
  evaluate.backbone: [fused-points, radiance-field]
reference: {evaluate.backbone: radiance-field, method: uniform}
executor: {name: local, workers: 1}
