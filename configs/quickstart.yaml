# Quickstart: train a small UPNet on the built-in procedural dataset, on a laptop CPU.
#   python -m pun_lightning fit --config configs/quickstart.yaml
# The `model:` and `data:` sections arrive with UPNet training (issue 5); until then `fit` reports
# that it is not yet available. Keys below are LightningCLI keys.
seed_everything: 0
trainer:
  accelerator: cpu
  devices: 1
  max_epochs: 10
