# The paper's UPNet training (PROTOCOL §3), meant for a GPU:
#   python -m pun_lightning fit --config configs/upnet_paper.yaml --data.root data/num --seed_everything 0
# Run three seeds (--seed_everything 0, 1, 2) and report mean ± std. ViT-S/16 at 224 px with timm's
# ImageNet weights (pretrained: true needs the network or a filled timm cache; offline, set
# model.pretrained_path to a local weights file instead: nothing is then downloaded), batch 32, 100 epochs,
# AdamW 1e-4, weight decay 1e-4, no scheduler, MSE on the raw PSNR map. Data: a NUM dataset at 64 px
# (data_gen or import-num). On one GPU: float32 weights and accumulation, matmuls as TF32 (docs/training.md,
# "On a GPU"; benchmarks/gpu_first_run.py compares it with FP32 and bf16-mixed). Without a GPU the run
# stops in one line; `--trainer.accelerator cpu` runs it on the CPU regardless.
# The shared settings are in base/upnet.yaml; `--print_config` prints the resolved whole.
config: base/upnet.yaml
trainer.accelerator: gpu
trainer.max_epochs: 100
trainer.precision: 32-true
float32_matmul_precision: high
trainer.default_root_dir: runs/upnet_paper
trainer.logger.init_args.name: upnet_paper
trainer.logger.init_args.save_dir: runs/upnet_paper
trainer.callbacks:
  - class_path: lightning.pytorch.callbacks.ModelCheckpoint  # the best epoch by val/mse
    init_args:
      monitor: val/mse
      mode: min
      filename: best-{epoch:03d}
  # The latest epoch, and last.ckpt linked to it (what `--ckpt_path last` resumes). A separate callback:
  # with a monitor, Lightning 2.6 writes last.ckpt only when the monitored checkpoint improves.
  - class_path: lightning.pytorch.callbacks.ModelCheckpoint
    init_args:
      filename: latest-{epoch:03d}
      save_last: link
  - class_path: callbacks.UMapPlots
    init_args:
      num_samples: 4
      every_n_epochs: 10
model.backbone: vit_small_patch16_224
model.pretrained: true
model.lr: 0.0001
model.standardize_targets: false
model.warmup_epochs: 0
model.cosine: false
data.root: data/num
data.image_size: null  # timm's data config: bicubic resize to 248, centre crop 224, mean = std = 0.5
data.num_workers: 8
data.shuffle_buffer: 5000
data.generate_config: null
