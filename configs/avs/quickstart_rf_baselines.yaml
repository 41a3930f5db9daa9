# The baselines that retrain a radiance field after every view (wd, activenerf, nvf; 40 warm-started steps
# per added view) next to pun and random, on 1 validation object, scored with the radiance field:
#   python -m pun_lightning evaluate --config configs/avs/quickstart_rf_baselines.yaml
# timing.md gives PUN's speed-up over each (select + render + inference + retrain). About 10 minutes
# on 2 CPU cores. Results: runs/avs/quickstart_rf_baselines; studies/backbones/README.md.
# Keys not set here are evaluate's defaults (`python -m pun_lightning evaluate --print_config`).
out_dir: runs/avs/quickstart_rf_baselines
ckpt: runs/quickstart/**/checkpoints/last.ckpt
banks: data/banks/quickstart-val
bank_config: configs/bank/quickstart.yaml
methods: [pun, random, wd, activenerf, nvf]
seeds: [0]
score_at: [10, 20]
max_objects: 1
backbone: radiance-field
