# NUM-light (PROTOCOL §5): the paper's NUM-inst banks (configs/bank/paper_test.yaml) under the default
# lighting plus a 1000 W white point light at (2, -2, 3), which the model never saw in training.
#   python -m data_gen bank --config configs/bank/paper_test_light.yaml
out_dir: data/banks/paper-test-light
data_config: configs/data/paper.yaml
split: test
max_objects: null
num_views: 1024
seed: 0
eval_samples: 256
resolution_px: 512
lighting: num_light
device: GPU  # Cycles on the GPU (a CPU machine: --device CPU, hours an object)
