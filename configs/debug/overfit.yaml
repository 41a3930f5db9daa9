# Overlay: overfit a few batches (the loss should fall by orders of magnitude).
trainer:
  overfit_batches: 4
  max_epochs: 50
  check_val_every_n_epoch: 50
  logger: false
  callbacks: []
  enable_checkpointing: false
