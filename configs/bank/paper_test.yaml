# View banks of the paper's NUM-inst objects (the test split) at 512 px, the reference's evaluation
# resolution (UPNet sees each view resized to its input by its own transform). For a GPU machine:
#   python -m data_gen bank --config configs/bank/paper_test.yaml
out_dir: data/banks/paper-test
data_config: configs/data/paper.yaml
split: test
max_objects: null
num_views: 1024
seed: 0
eval_samples: 256  # a nearly noise-free ground truth for the 40 evaluation views
resolution_px: 512
device: GPU  # Cycles on the GPU (a CPU machine: --device CPU, hours an object)
