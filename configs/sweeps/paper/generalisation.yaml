# Generalisation without retraining at the paper's scale: the configs/avs/paper.yaml model and methods
# on NUM-inst and its NUM-light and NUM-cam-dist variants (configs/bank/paper_test{,_light,_camdist}.yaml),
# each row against uniform of its own variant. Set the partition for your cluster in
# configs/sweeps/include/slurm_gpu.yaml.
#   python -m pun_lightning sweep run --config configs/sweeps/paper/generalisation.yaml
include: ../include/slurm_gpu.yaml  # the Slurm executor of the GPU tier
name: paper-generalisation
out_dir: runs/sweeps/paper-generalisation
evaluate: configs/avs/paper.yaml
fixed:
  evaluate.methods: [pun, uniform, random]
  evaluate.suites: null
zip:
  - evaluate.banks: [data/banks/paper-test, data/banks/paper-test-light, data/banks/paper-test-camdist]
    evaluate.bank_config: [configs/bank/paper_test.yaml, configs/bank/paper_test_light.yaml,
                           configs/bank/paper_test_camdist.yaml]
reference: {method: uniform}
