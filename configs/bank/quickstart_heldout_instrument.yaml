# View banks of the quickstart's held-out categories (NUM-cat: car and chair, never trained on)
# for the verdict on the new instrument (configs/avs/quickstart_instrument_verdict.yaml,
# studies/instrument/README.md): the ground truth only. Its candidates are rendered on demand
# (candidates: rendered), so the bank's own dense views are few.
#   python -m data_gen bank --config configs/bank/quickstart_heldout_instrument.yaml
out_dir: data/banks/quickstart-heldout-instrument
data_config: configs/data/quickstart.yaml
split: heldout
max_objects: null
num_views: 64  # unused by rendered candidates; kept small
seed: 0
eval_samples: 64  # the 40 ground-truth views at 64 samples
field_samples: 32  # the images a reconstruction trains on: a noise floor of 43.6 dB (30.8 at the data's 4)
holdout_views: 48  # the held-out evaluation grid (geometry.holdout_c2w)
