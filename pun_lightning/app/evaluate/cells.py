"""Cell records: one JSON file per scored object, method and seed in ``out_dir/cells/``, with the
settings it was scored with (``resume`` refuses a cell of other settings) and where it was scored."""

from __future__ import annotations

import functools
import json
import os
import socket
import time
from pathlib import Path
from typing import Any

from pun_lightning.formats.banks import across_categories
from pun_lightning.formats.records import read_record

#: The folder of ``out_dir`` that holds one record per scored cell (``resume``).
CELLS = "cells"


@functools.cache
def host() -> dict[str, Any]:
    """Where a cell was scored: torch's version, the CPU's vector instructions that its kernels use, the
    threads and the CPU's model. Not a setting (resume does not compare it): a fit is the same to the bit
    on one machine, build and thread count, but another CPU (AVX2 against AVX-512) sums in another
    order, and a 20-view score can move by a few hundredths of a dB (studies/scorer_settings/README.md,
    "The same field, less CPU")."""
    import torch

    cpuinfo = Path("/proc/cpuinfo")
    lines = cpuinfo.read_text().splitlines() if cpuinfo.exists() else []
    model = next((line.split(":", 1)[1].strip() for line in lines if line.startswith("model name")), None)
    return {
        "torch": torch.__version__,
        "cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "threads": torch.get_num_threads(),
        "cpu": model,
    }


def read_cell(path: Path, settings: dict[str, Any]) -> dict[str, Any] | None:
    """The record of a cell scored before with ``settings`` (None: not scored yet, or an unreadable record,
    set aside as ``<name>.corrupt`` and scored again: ``formats.records.read_record``); one scored with
    other settings raises ``ValueError`` naming the keys that differ."""
    record = read_record(path, "evaluate", "this run scores it again", keys=("settings", "scores", "timing"))
    if record is None:
        return None
    before = record["settings"]
    differing = sorted(key for key in {*before, *settings} if before.get(key) != settings.get(key))
    if differing:
        raise ValueError(
            f"{path}: scored with other settings (keys {differing} differ); resume needs the "
            "settings of the run it continues: use another out_dir, or remove that folder"
        )
    return record


def scored_objects(out: Path, max_objects: int | None = None) -> list[str]:
    """The objects that the cells in ``out/cells/`` name (each record's ``timing.object``), in
    ``across_categories`` order, the first ``max_objects``: what ``scored_only`` reports where the run's
    banks are not on this machine (an object with no cell yet is then not counted as pending)."""
    names = set()
    for path in sorted((out / CELLS).glob("*.json")):
        record = read_record(path, "evaluate", "scored_only leaves it out", keys=("timing",))
        if record is not None:
            names.add(record["timing"]["object"])
    return across_categories(sorted(names))[:max_objects]


def cell_record(method: str, settings: dict[str, Any], run, name: str, seed: int) -> dict[str, Any]:
    """The record of one scored cell: its method, settings, host, scores by number of views, and the
    selection's timings and resources with the scoring time, its object and seed (a ``ScoredRun``)."""
    log = run.log
    timing = {**log.timings, **log.resources, "score_s": run.score_s, "fallbacks": log.fallbacks}
    return {
        "method": method,
        "settings": settings,
        "host": host(),
        "scores": {str(k): v for k, v in run.scores.items()},
        "timing": {**timing, "object": name, "seed": seed},
    }


def claim(cell: Path, timeout_min: float | None = None) -> bool:
    """Claim ``cell`` for this process: create ``<cell>.claim`` exclusively (an atomic create, on one
    machine and on a shared file system), naming the host, the process and the time. False when
    another task holds it. A claim is taken over when it is stale: its process is gone (the same host),
    or it is older than ``timeout_min`` minutes (another host, whose processes this one cannot see:
    a killed array task's claim waits that long). An unreadable claim is a writer caught mid-write:
    held."""
    path = claim_path(cell)
    path.parent.mkdir(parents=True, exist_ok=True)
    mine = {"host": socket.gethostname(), "pid": os.getpid(), "started": time.time()}
    for _ in range(2):
        try:
            with open(path, "x") as handle:
                json.dump(mine, handle)
            return True
        except FileExistsError:
            if not _stale(path, timeout_min):
                return False
            path.unlink(missing_ok=True)  # a killed task's claim: take it over (once)
    return False


def release(cell: Path) -> None:
    """Remove this process's claim of ``cell`` (a claim of another process is left alone)."""
    path = claim_path(cell)
    try:
        holder = json.loads(path.read_text())
    except (OSError, ValueError):
        return
    if holder.get("pid") == os.getpid() and holder.get("host") == socket.gethostname():
        path.unlink(missing_ok=True)


def claim_path(cell: Path) -> Path:
    return cell.with_name(cell.name + ".claim")


def _stale(path: Path, timeout_min: float | None) -> bool:
    try:
        holder = json.loads(path.read_text())
    except (OSError, ValueError):
        return False
    if holder.get("host") == socket.gethostname():
        try:
            os.kill(int(holder["pid"]), 0)
        except ProcessLookupError:
            return True
        except PermissionError:
            return False
        return False
    return timeout_min is not None and time.time() - float(holder.get("started", 0)) > 60 * timeout_min
