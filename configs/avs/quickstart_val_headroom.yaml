# The headroom of a sequential policy on the new instrument (studies/instrument/README.md, section 6): greedy
# selection with the true field (greedy-field: of each step's first 8 candidates, the one whose field fitted
# with it is best at the 40 evaluation views) against the coverage baselines, on the first 5 validation
# objects, at 5, 10 and 20 views, on both evaluation grids:
#   python -m data_gen bank --config configs/bank/quickstart_val_instrument.yaml
#   python -m pun_lightning evaluate --config configs/avs/quickstart_val_headroom.yaml
# greedy-field fits 8 fields a step (152 fits for 20 views): about an hour an object on 2 CPU cores. The run
# resumes where it stopped (resume: its cells are in runs/avs/quickstart_val_headroom/cells/).
out_dir: runs/avs/quickstart_val_headroom
banks: data/banks/quickstart-val-instrument
bank_config: configs/bank/quickstart_val_instrument.yaml
max_objects: 5
methods: [uniform, uniform-budget, farthest, greedy-field]
seeds: [0]
score_at: [5, 10, 20]
resume: true
backbone: radiance-field
# the new instrument's field (benchmarks/instrument.py, NEW)
radiance_field: {resolution: 96, hull_resolution: 96, sh_degree: 1, sh_step: 0.2, iterations: 600, lr_final: 0.03}
holdout_views: 48
