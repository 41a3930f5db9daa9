# Generalisation without retraining at the paper's scale: the configs/avs/paper.yaml model and methods
# on NUM-inst and its NUM-light and NUM-cam-dist variants (configs/bank/paper_test{,_light,_camdist}.yaml),
# each row against uniform of its own variant. Set the partition for your cluster.
#   python -m pun_lightning sweep run --config configs/sweeps/paper/generalisation.yaml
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
executor:
  name: slurm
  parameters:
    slurm_partition: gpu  # your cluster's
    timeout_min: 720
    gpus_per_node: 1
    cpus_per_task: 8
    mem_gb: 64
    slurm_array_parallelism: 8
