# The paper's UPNet training (PROTOCOL §3), meant for a GPU:
#   python -m pun_lightning fit --config configs/upnet_paper.yaml --data.root data/num --seed_everything 0
# Run three seeds (--seed_everything 0, 1, 2) and report mean ± std. ViT-S/16 at 224 px with timm's
# ImageNet weights (pretrained: true needs the network or a filled timm cache; offline, set
# model.pretrained_path to a local weights file instead), batch 32, 100 epochs, AdamW 1e-4, weight decay
# 1e-4, no scheduler, MSE on the raw PSNR map. Data: a NUM dataset at 64 px (data_gen or import-num).
seed_everything: 0
trainer:
  accelerator: auto
  devices: 1
  max_epochs: 100
  precision: 32-true
  default_root_dir: runs/upnet_paper
  logger:
    class_path: lightning.pytorch.loggers.WandbLogger
    init_args:
      project: pun-lightning
      name: upnet_paper
      save_dir: runs/upnet_paper
      offline: true
  callbacks:
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint
      init_args:
        monitor: val/mse
        mode: min
        save_last: true
        filename: best-{epoch:03d}
    - class_path: callbacks.UMapPlots
      init_args:
        num_samples: 4
        every_n_epochs: 10
model:
  backbone: vit_small_patch16_224
  num_anchors: 48
  pretrained: true
  lr: 0.0001
  weight_decay: 0.0001
  standardize_targets: false
  warmup_epochs: 0
  cosine: false
data:
  root: data/num
  metric: psnr
  nside: 2
  image_size: null  # timm's data config: bicubic resize to 248, centre crop 224, mean = std = 0.5
  batch_size: 32
  num_workers: 8
  shuffle_buffer: 5000
  generate_config: null
