# Active view selection scored with a radiance field trained from scratch on the chosen views (not the
# fused points of configs/avs/quickstart.yaml, which saturate): the quickstart model on 4 of the 14
# validation objects, on 2 CPU cores in about 25 minutes after fit.
#   python -m pun_lightning fit --config configs/quickstart.yaml        # first (the model)
#   python -m pun_lightning evaluate --config configs/avs/quickstart_rf.yaml
# The NeRF-retraining baselines (wd, activenerf), slower, run on fewer objects:
#   configs/avs/quickstart_rf_baselines.yaml. Results: runs/avs/quickstart_rf; studies/backbones/README.md.
# Keys not set here are evaluate's defaults (`python -m pun_lightning evaluate --print_config`).
out_dir: runs/avs/quickstart_rf
ckpt: runs/quickstart/**/checkpoints/last.ckpt  # newest match
banks: data/banks/quickstart-val
bank_config: configs/bank/quickstart.yaml
methods: [pun, random, uniform, all-eval]
seeds: [0]
score_at: [5, 10, 20]
max_objects: 4  # 25 min alone on 2 cores (measured); studies/backbones/README.md reports --max_objects 6
backbone: radiance-field
