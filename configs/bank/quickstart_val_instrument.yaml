# The validation objects for the new instrument (studies/instrument/README.md): the candidates' RGBA, the
# images a reconstruction trains on, at 32 Cycles samples (noise floor 43.6 dB against 30.8 at the data's 4),
# UPNet's input still the 4-sample render it was trained on; the 40 ground-truth views at 64 samples.
#   python -m data_gen bank --config configs/bank/quickstart_val_instrument.yaml
out_dir: data/banks/quickstart-val-instrument
data_config: configs/data/quickstart.yaml
split: val
max_objects: null
num_views: 512
seed: 0
eval_samples: 64
field_samples: 32
holdout_views: 48  # the held-out evaluation grid (studies/instrument, section 4)
