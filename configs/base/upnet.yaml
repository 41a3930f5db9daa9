# What every UPNet training run shares. An experiment config includes it with `config: base/upnet.yaml`
# (paths are relative to the including file) and then sets only what differs, as dotted keys
# (`trainer.max_epochs: 15`): after an include, a nested block such as `trainer: {max_epochs: 15}` would
# replace the whole group with its defaults (jsonargparse), where a dotted key changes one value.
# List values (trainer.callbacks) are replaced whole, so each experiment lists its callbacks.
seed_everything: 0
trainer:
  devices: 1
  logger:
    class_path: lightning.pytorch.loggers.WandbLogger
    init_args:
      project: pun-lightning
      offline: true  # runs stay on disk; `wandb sync <save_dir>/wandb/offline-run-*` uploads them later
model:
  weight_decay: 0.0001
data:
  metric: psnr
  nside: 2
  batch_size: 32
