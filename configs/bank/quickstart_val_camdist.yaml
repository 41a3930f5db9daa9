# NUM-cam-dist (PROTOCOL §5): the quickstart validation objects' banks with every camera at
# 2.732 / 1.5 = 1.8213 instead of 2.732 (the object fills more of the frame and may leave it), which
# the model never saw in training. For configs/sweeps/generalisation.yaml.
#   python -m data_gen bank --config configs/bank/quickstart_val_camdist.yaml
out_dir: data/banks/quickstart-val-camdist
data_config: configs/data/quickstart.yaml
split: val
max_objects: null
num_views: 512
seed: 0
radius_m: 1.8213
