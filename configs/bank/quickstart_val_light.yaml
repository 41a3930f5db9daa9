# NUM-light (PROTOCOL §5): the quickstart validation objects' banks under the default lighting plus a
# 1000 W white point light at (2, -2, 3), which the model never saw in training. For
# configs/sweeps/generalisation.yaml; same objects, poses and seeds as configs/bank/quickstart.yaml.
#   python -m data_gen bank --config configs/bank/quickstart_val_light.yaml
out_dir: data/banks/quickstart-val-light
data_config: configs/data/quickstart.yaml
split: val
max_objects: null
num_views: 512
seed: 0
lighting: num_light
