# Ablation: the UMap metric UPNet learns, at the paper's scale: a configs/upnet_paper.yaml model per
# metric and training seed on the NUM dataset in data/num (configs/data/paper.yaml), each evaluated on
# configs/avs/paper.yaml's suites. The lpips models need LPIPS labels (lpips_weights in the data config
# when the dataset is generated); without them their fits fail naming the missing metric, the other
# cells go on, and the table marks them. Set the partition for your cluster.
#   python -m pun_lightning sweep run --config configs/sweeps/paper/metric.yaml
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
executor:
  name: slurm
  parameters:
    slurm_partition: gpu  # your cluster's
    timeout_min: 720
    gpus_per_node: 1
    cpus_per_task: 8
    mem_gb: 64
    slurm_array_parallelism: 8
