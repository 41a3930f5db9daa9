"""Ablation sweeps: a grid over the keys of a fit and an evaluate config, run as resumable cells.

- ``config``: ``SweepConfig`` (the grid, zipped keys, reference, executor) and the content hashes
  that name datasets, models and cells;
- ``stages``: the three job kinds (generate a dataset, train a model, evaluate a cell);
- ``executors``: this process, a local process pool, or Slurm job arrays through submitit;
- ``runner``: ``plan`` and ``run`` (wave by wave, skipping finished jobs), ``status``;
- ``table``: the table of finished cells, with paired differences from the reference, and its figure;
- ``cli``: ``python -m pun_lightning sweep {run,status,table} --config configs/sweeps/<name>.yaml``.

docs/ablations.md describes the configs and a cluster run.
"""

from pun_lightning.app.sweep.config import SweepConfig, SweepError, load_sweep_config
from pun_lightning.app.sweep.runner import plan, run, status
from pun_lightning.app.sweep.table import write_table

__all__ = ["SweepConfig", "SweepError", "load_sweep_config", "plan", "run", "status", "write_table"]
