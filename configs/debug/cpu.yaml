# Overlay: run on the CPU, one process, data loading in the main process.
trainer:
  accelerator: cpu
  devices: 1
  strategy: auto
data:
  num_workers: 0
