# How high can the radiance field go? The upper bound (all-eval: the field trained on the 40 evaluation
# views and scored on them) against grid resolution and steps, on 2 validation objects with 64-sample
# ground truth (configs/bank/quickstart_val64.yaml). No model is needed. CPU tier.
#   python -m pun_lightning sweep run --config configs/sweeps/upper_bound.yaml
name: upper-bound
out_dir: runs/sweeps/upper_bound
evaluate: configs/avs/quickstart_rf.yaml
fixed:
  evaluate.banks: data/banks/quickstart-val64
  evaluate.bank_config: configs/bank/quickstart_val64.yaml
  evaluate.methods: [all-eval]
  evaluate.max_objects: 2
zip:
  - evaluate.radiance_field.resolution: [64, 96, 128]
    evaluate.radiance_field.hull_resolution: [64, 96, 128]
grid:
  evaluate.radiance_field.iterations: [300, 1200]
reference: {evaluate.radiance_field.resolution: 64, evaluate.radiance_field.iterations: 300, method: all-eval}
executor: {name: local, workers: 1}
