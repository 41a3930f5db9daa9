# Included by the GPU-tier sweeps (configs/sweeps/paper/*.yaml: `include: ../include/slurm_gpu.yaml`): one
# Slurm array task per cell through submitit, one GPU each. Set the partition for your cluster here, once.
# A sweep changes one setting by naming it: executor: {parameters: {slurm_array_parallelism: 6}}.
executor:
  name: slurm
  parameters:
    slurm_partition: gpu  # your cluster's
    timeout_min: 720
    gpus_per_node: 1
    cpus_per_task: 8
    mem_gb: 64
    slurm_array_parallelism: 8
