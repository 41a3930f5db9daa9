# View banks of the quickstart validation objects, for `evaluate` and the AVSRollout callback:
#   python -m data_gen bank --config configs/bank/quickstart.yaml
# Objects, render settings and camera radius come from the data config (what the model saw).
out_dir: data/banks/quickstart-val
data_config: configs/data/quickstart.yaml
split: val
max_objects: null
num_views: 512
seed: 0
