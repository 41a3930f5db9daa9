# View banks of 2 quickstart validation objects with 64-sample ground truth (the 40 evaluation views),
# for measuring how high the radiance field can go (configs/sweeps/upper_bound.yaml, backbones.yaml):
# at 4 samples, the evaluation views' own noise caps a perfect reconstruction at ~31 dB (studies/backbones/README.md).
#   python -m data_gen bank --config configs/bank/quickstart_val64.yaml
out_dir: data/banks/quickstart-val64
data_config: configs/data/quickstart.yaml
split: val
max_objects: 2
num_views: 512
seed: 0
eval_samples: 64
pool_radii: [2.0]  # the reference baselines observe at radius 2 (pun_lightning.avs.plans): rendered once, shared
