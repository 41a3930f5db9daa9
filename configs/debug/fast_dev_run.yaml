# Overlay: one batch of train/val/test to check that everything runs.
#   python -m pun_lightning fit --config configs/quickstart.yaml --config configs/debug/fast_dev_run.yaml
trainer:
  fast_dev_run: true
