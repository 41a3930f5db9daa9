# Active view selection on the quickstart model and the validation objects of the quickstart data:
#   python -m pun_lightning fit --config configs/quickstart.yaml        # first (the model)
#   python -m pun_lightning evaluate --config configs/avs/quickstart.yaml
# View banks are rendered on the first run (configs/bank/quickstart.yaml). Results: runs/avs/quickstart.
out_dir: runs/avs/quickstart
ckpt: runs/quickstart/**/checkpoints/last.ckpt  # newest match
banks: data/banks/quickstart-val
bank_config: configs/bank/quickstart.yaml
methods: [pun, pun-oracle, random, uniform, farthest, all-eval]
seeds: [0, 1, 2]
num_views: 20
num_candidates: 512
score_at: [1, 2, 5, 10, 20]
max_objects: null  # all 14 validation objects: one per non-held-out category (stratified splits)
policy: {filter: small, aggregation: all, threshold: 0.1}
cr_threshold: 0.01
surface_samples: 10000
coverage_px: 512  # rays per side for Vis: the reference evaluation resolution (64 px rays miss small faces)
lpips_weights: null
