"""``fit --ckpt_path last``: continue the latest run of the same root, under the same logger run.

Lightning resolves ``last`` inside the checkpoint folder of the *current* logger run, and a W&B logger
starts a new run id (so a new folder) on every launch: the resumed fit found nothing and started from
epoch 0 with only a warning. Here ``last`` is resolved before anything is built:

- the newest ``last.ckpt`` under ``trainer.default_root_dir``, the logger's ``save_dir`` and any
  ``ModelCheckpoint`` ``dirpath`` of the config is the run to continue;
- its logger run (``UPNet`` stores ``logger_version`` in every checkpoint) is given to the logger as
  ``id`` (W&B) or ``version`` (CSV, TensorBoard), so the checkpoints go on in the same folder and the
  metrics in the same run;
- Lightning then restores the epoch, the optimizer and scheduler state and the callbacks from it.

With no ``last.ckpt`` anywhere there, the fit starts a new run and says so (a kill-and-rerun script
may pass ``--ckpt_path last`` from the first launch on).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from pun_lightning.formats.checkpoints import CheckpointError, read_checkpoint
from pun_lightning.training.upnet import LOGGER_VERSION_KEY

LAST = "last.ckpt"


def _get(namespace: Any, key: str, default: Any = None) -> Any:
    value = namespace.get(key, default) if hasattr(namespace, "get") else getattr(namespace, key, default)
    return default if value is None else value


def _loggers(trainer: Any) -> list[Any]:
    """The logger entries of a parsed trainer config (class_path / init_args namespaces)."""
    logger = _get(trainer, "logger")
    if logger in (None, False, True):
        return []
    return [entry for entry in (logger if isinstance(logger, list) else [logger]) if _get(entry, "class_path")]


def search_roots(trainer: Any) -> list[Path]:
    """Where a previous run of this config wrote its checkpoints."""
    roots = [Path(_get(trainer, "default_root_dir", "."))]
    for logger in _loggers(trainer):
        save_dir = _get(_get(logger, "init_args", {}), "save_dir")
        if save_dir is not None:
            roots.append(Path(save_dir))
    for callback in _get(trainer, "callbacks", []) or []:
        dirpath = _get(_get(callback, "init_args", {}), "dirpath") if hasattr(callback, "get") else None
        if dirpath is not None:
            roots.append(Path(dirpath))
    return roots


def latest_last_checkpoint(roots: list[Path]) -> Path | None:
    """The most recently written ``last.ckpt`` under any of ``roots``."""
    found = {Path(os.path.abspath(path)) for root in roots if root.is_dir() for path in root.rglob(LAST)}
    return max(found, key=lambda path: path.stat().st_mtime_ns, default=None)


def resolve_last(config: Any) -> tuple[str, dict[str, Any] | None]:
    """Rewrite a parsed ``fit`` config whose ``ckpt_path`` is ``last`` (see the module docstring);
    returns the line to print and the checkpoint found (None: a new run)."""
    trainer = config["trainer"]
    roots = search_roots(trainer)
    path = latest_last_checkpoint(roots)
    where = ", ".join(sorted({str(root) for root in roots}))
    if path is None:
        config["ckpt_path"] = None
        return f"--ckpt_path last: no {LAST} under {where}; starting a new run", None
    try:
        checkpoint = read_checkpoint(path, "--ckpt_path last:")
    except CheckpointError as error:  # a file cut by a kill while it was written, or one that would run code
        raise CheckpointError(f"{error}; remove it to resume from an earlier one") from None
    version = checkpoint.get(LOGGER_VERSION_KEY)
    config["ckpt_path"] = str(path)
    kept = []
    for logger in _loggers(trainer):
        init_args = logger["init_args"]
        field = "id" if logger["class_path"].endswith("WandbLogger") else "version"
        if version is not None and _get(init_args, field) is None:
            init_args[field] = version
            kept.append(f"{logger['class_path'].rsplit('.', 1)[-1]} {field} {version}")
    epoch = checkpoint.get("epoch")
    run = f" in the same logger run ({', '.join(kept)})" if kept else ""
    return f"--ckpt_path last: resuming {path} (after epoch {epoch}){run}", checkpoint
