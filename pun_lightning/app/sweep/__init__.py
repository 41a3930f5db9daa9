"""Ablation sweeps: a grid over the keys of a fit and an evaluate config, run as resumable cells.

- ``config``: ``SweepConfig`` (the grid, zipped keys, reference, executor) and the content hashes
  that name datasets, models and cells;
- ``stages``: the three job kinds (generate a dataset, train a model, evaluate a cell);
- ``executors``: this process, a local process pool, or Slurm job arrays through submitit;
- ``runner``: ``plan`` and ``run`` (wave by wave, skipping finished jobs), ``status``;
- ``table``: the table of finished cells, with paired differences from the reference, and its figure;
- ``cli``: ``python -m pun_lightning sweep {run,status,table} --config configs/sweeps/<name>.yaml``.

docs/ablations.md describes the configs and a cluster run. The names below load on first use, so
that ``sweep --help`` (``cli``) imports none of the stack.
"""

import importlib

_HOMES = {"SweepConfig": "config", "SweepError": "config", "load_sweep_config": "config", "plan": "runner",
          "run": "runner", "status": "runner", "write_table": "table"}  # fmt: skip
__all__ = list(_HOMES)


def __getattr__(name: str):
    if name in _HOMES:
        return getattr(importlib.import_module(f"pun_lightning.app.sweep.{_HOMES[name]}"), name)
    raise AttributeError(f"module 'pun_lightning.app.sweep' has no attribute {name!r}")
