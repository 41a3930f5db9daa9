# View banks of the quickstart's validation objects at the verdict's settings (configs/bank/quickstart_test.yaml
# with split val): where the verdict's questions are measured before they are asked of the test and held-out
# objects (studies/spread_control/spread_control.py: does the spread of 5 views set their score?):
#   python -m data_gen bank --config configs/bank/quickstart_val_verdict.yaml
out_dir: data/banks/quickstart-val-verdict
data_config: configs/data/quickstart.yaml
split: val
max_objects: null
num_views: 512
seed: 0
eval_samples: 64  # as the test banks: the 40 ground-truth views at 64 samples
pool_radii: [2.0]  # as the test banks: the reference baselines' radius-2 views
holdout_views: 48  # the held-out evaluation grid (studies/instrument, section 4)
