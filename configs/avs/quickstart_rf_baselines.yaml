# The baselines that retrain a radiance field after every view (wd, activenerf; 40 warm-started steps
# per added view) next to pun and random, on 1 validation object, scored with the radiance field:
#   python -m pun_lightning evaluate --config configs/avs/quickstart_rf_baselines.yaml
# timing.md gives PUN's speed-up over each (select + render + inference + retrain). About 10 minutes
# on 2 CPU cores. Results: runs/avs/quickstart_rf_baselines, docs/avs.md.
out_dir: runs/avs/quickstart_rf_baselines
ckpt: runs/quickstart/**/checkpoints/last.ckpt
banks: data/banks/quickstart-val
bank_config: configs/bank/quickstart.yaml
methods: [pun, random, wd, activenerf]
seeds: [0]
num_views: 20
num_candidates: 512
score_at: [10, 20]
max_objects: 1
policy: {filter: small, aggregation: all, threshold: 0.1}
coverage_px: 512
backbone: radiance-field
radiance_field: {}
