# Generalisation without retraining: the quickstart model on the NUM-light and NUM-cam-dist variants
# of its 4 validation objects (PROTOCOL §5; banks configs/bank/quickstart_val_{light,camdist}.yaml),
# against the default banks. Each row is compared with uniform of its own variant. CPU tier.
#   python -m pun_lightning fit --config configs/quickstart.yaml           # first (the model)
#   python -m pun_lightning sweep run --config configs/sweeps/generalisation.yaml
name: generalisation
out_dir: runs/sweeps/generalisation
evaluate: configs/avs/quickstart_rf.yaml
fixed:
  evaluate.methods: [pun, uniform, random]
  evaluate.score_at: [20]
  evaluate.max_objects: 4
zip:
  - evaluate.banks: [data/banks/quickstart-val, data/banks/quickstart-val-light, data/banks/quickstart-val-camdist]
    evaluate.bank_config: [configs/bank/quickstart.yaml, configs/bank/quickstart_val_light.yaml,
                           configs/bank/quickstart_val_camdist.yaml]
reference: {method: uniform}
executor: {name: local, workers: 1}
