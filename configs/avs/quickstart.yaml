# Active view selection on the quickstart model and the validation objects of the quickstart data:
#   python -m pun_lightning fit --config configs/quickstart.yaml        # first (the model)
#   python -m pun_lightning evaluate --config configs/avs/quickstart.yaml
# View banks are rendered on the first run (configs/bank/quickstart.yaml). Results: runs/avs/quickstart.
# The rest is evaluate's defaults (`python -m pun_lightning evaluate --print_config` shows them): the
# methods pun, pun-oracle, random, uniform, farthest and all-eval; seeds 0, 1, 2; 20 views from 512
# candidates; all 14 validation objects (one per non-held-out category); PUN's small+all@0.1 policy;
# Vis from 512 rays a side (the reference's evaluation resolution: 64 px rays miss small faces).
out_dir: runs/avs/quickstart
ckpt: runs/quickstart/**/checkpoints/last.ckpt  # newest match
banks: data/banks/quickstart-val
bank_config: configs/bank/quickstart.yaml
score_at: [1, 2, 5, 10, 20]
