# The policy issue's first candidate on the validation objects (tuning only: no test or held-out object):
# cap-lattice (a budget-aware coverage schedule: exactly k views on a cap around the first view that grows
# with the budget) against the coverage baselines and random, at 5 and 10 views, on the new instrument
# (the 32-sample field images, the converged field, fresh candidates, both evaluation grids):
#   python -m data_gen bank --config configs/bank/quickstart_val_instrument.yaml
#   python -m pun_lightning evaluate --config configs/avs/quickstart_val_cap_lattice.yaml
out_dir: runs/avs/quickstart_val_cap_lattice
banks: data/banks/quickstart-val-instrument
bank_config: configs/bank/quickstart_val_instrument.yaml
max_objects: 5
candidates: rendered
holdout_views: 48
methods: [uniform-budget, cap-lattice, farthest, random]
seeds: [0, 1, 2]
num_views: 10
score_at: [5, 10]
resume: true
backbone: radiance-field
# the new instrument's field (benchmarks/instrument.py, NEW)
radiance_field: {resolution: 96, hull_resolution: 96, sh_degree: 1, sh_step: 0.2, iterations: 600, lr_final: 0.03}
