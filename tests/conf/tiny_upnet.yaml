# A tiny UPNet for tests on the tiny shards written by tests/conftest.py.
seed_everything: 0
trainer:
  accelerator: cpu
  devices: 1
  max_epochs: 1
  logger: false
  enable_progress_bar: false
  enable_model_summary: false
model:
  backbone: vit_tiny_patch16_224
  backbone_kwargs: {patch_size: 8, depth: 2, embed_dim: 32, num_heads: 2}
  lr: 0.001
  standardize_targets: true
data:
  metric: psnr
  nside: 2
  image_size: 32
  batch_size: 8
  num_workers: 0
  shuffle_buffer: 16
