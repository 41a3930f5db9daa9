# NUM-cam-dist (PROTOCOL §5): the paper's NUM-inst banks (configs/bank/paper_test.yaml) with every
# camera at 2.732 / 1.5 = 1.8213, a distance the model never saw in training.
#   python -m data_gen bank --config configs/bank/paper_test_camdist.yaml
out_dir: data/banks/paper-test-camdist
data_config: configs/data/paper.yaml
split: test
max_objects: null
num_views: 1024
seed: 0
eval_samples: 256
resolution_px: 512
radius_m: 1.8213
device: GPU  # Cycles on the GPU (a CPU machine: --device CPU, hours an object)
