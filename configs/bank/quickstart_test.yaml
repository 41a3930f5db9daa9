# View banks of the quickstart's test objects (NUM-inst: novel instances of the training categories), for the paper's protocol:
#   python -m data_gen bank --config configs/bank/quickstart_test.yaml
# (evaluate renders the ones it uses: configs/avs/quickstart_protocol.yaml). Objects, render settings and
# camera radius come from the data config (what the model saw).
out_dir: data/banks/quickstart-test
data_config: configs/data/quickstart.yaml
split: test
max_objects: null
num_views: 512
seed: 0
eval_samples: 64  # the 40 ground-truth views at 64 samples: at 4 their noise alone caps a perfect reconstruction at ~31 dB
pool_radii: [2.0]  # the reference baselines observe at radius 2 (pun_lightning.avs.plans): rendered once, shared
