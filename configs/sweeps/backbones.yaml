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
zip:  # the field at the 64³ of quickstart_rf.yaml and at the 96³ of quickstart_protocol.yaml
  - evaluate.backbone: [fused-points, radiance-field, radiance-field]
    evaluate.radiance_field.resolution: [64, 64, 96]
    evaluate.radiance_field.hull_resolution: [64, 64, 96]
reference: {evaluate.backbone: radiance-field, evaluate.radiance_field.resolution: 64, method: uniform}
executor: {name: local, workers: 1}
