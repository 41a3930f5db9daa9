# Ablation: the UMap metric UPNet learns, at the paper's scale: a configs/upnet_paper.yaml model per
# metric and training seed on the NUM dataset in data/num (configs/data/paper.yaml), each evaluated on
# configs/avs/paper.yaml's suites. The lpips models need LPIPS labels (lpips_weights in the data config
# when the dataset is generated); without them their fits fail naming the missing metric, the other
# cells go on, and the table marks them. Set the partition for your cluster in
# configs/sweeps/include/slurm_gpu.yaml.
#   python -m pun_lightning sweep run --config configs/sweeps/paper/metric.yaml
include: ../include/slurm_gpu.yaml  # the Slurm executor of the GPU tier
name: paper-metric
out_dir: runs/sweeps/paper-metric
fit: configs/upnet_paper.yaml
evaluate: configs/avs/paper.yaml
test_after_fit: true
fixed:
  evaluate.methods: [pun]
grid:
  fit.data.metric: [psnr, ssim, mse, lpips]
  fit.seed_everything: [0, 1, 2]
reference: {fit.data.metric: psnr}
