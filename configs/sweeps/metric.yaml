# Ablation: the UMap metric UPNet learns (psnr, ssim, mse, lpips), 3 training seeds each, CPU tier:
# 3-epoch fits on the quickstart dataset (generated once, shared by all models), PUN on 2 validation
# objects. LPIPS labels need local LPIPS-VGG weights in the data config (lpips_weights), which this
# machine cannot download: without them the quickstart dataset has no lpips maps, the 3 lpips fits
# fail at once with the dataset's reason, `run` exits 1, and the table lists them with it. With
# weights (a data config that names them), the same sweep trains and evaluates them.
#   python -m pun_lightning sweep run --config configs/sweeps/metric.yaml
name: metric
out_dir: runs/sweeps/metric
fit: configs/quickstart.yaml
evaluate: configs/avs/quickstart_rf.yaml
test_after_fit: true
fixed:
  fit.trainer.max_epochs: 3
  evaluate.methods: [pun]
  evaluate.score_at: [20]
  evaluate.max_objects: 2
grid:
  fit.data.metric: [psnr, ssim, mse, lpips]
  fit.seed_everything: [0, 1, 2]
reference: {fit.data.metric: psnr}
executor: {name: local, workers: 1}
