"""Cell records: one JSON file per scored object, method and seed in ``out_dir/cells/``, with the
settings it was scored with (``resume`` refuses a cell of other settings) and where it was scored."""

from __future__ import annotations

import functools
import json
import math
import os
import socket
import time
from pathlib import Path
from typing import Any

from pun_lightning.avs.methods import get_method
from pun_lightning.formats.banks import across_categories
from pun_lightning.formats.records import read_record, set_aside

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


def read_cell(path: Path, settings: dict[str, Any], method: str, name: str, seed: int) -> dict[str, Any] | None:
    """The record of the cell of ``name``, ``method`` and ``seed`` scored before with ``settings`` (None: not
    scored yet, or a record that is unreadable or not a whole cell, set aside as ``<name>.corrupt`` and
    scored again: ``formats.records.read_record``, ``cell_problem``); one scored with other settings
    raises ``ValueError`` naming the keys that differ."""
    record = read_record(path, "evaluate", "this run scores it again", keys=("settings", "scores", "timing"))
    if record is None:
        return None
    problem = cell_problem(record, method, name, seed)
    if problem is not None:
        set_aside(path, problem, "evaluate", "this run scores it again")
        return None
    before = record["settings"]
    differing = sorted(key for key in {*before, *settings} if before.get(key) != settings.get(key))
    if differing:
        raise ValueError(
            f"{path}: scored with other settings (keys {differing} differ); resume needs the "
            "settings of the run it continues: use another out_dir, or remove that folder"
        )
    return record


def _finite(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def cell_problem(record: dict[str, Any], method: str, name: str, seed: int) -> str | None:
    """Why ``record`` is not the whole cell of ``name``, ``method`` and ``seed`` (None: it is): its method,
    object or seed another; not a score at every number of views it was scored at (a fixed set, such as
    ``all-eval``, at one); a score that is not a finite number; settings or timings of the wrong type.
    A record that parses is not trusted for it: a cell missing a score shrank the n of a row in silence,
    a NaN left one column, an edited method was tabulated under the new name."""
    settings, scores, timing = record.get("settings"), record.get("scores"), record.get("timing")
    if not isinstance(settings, dict) or not isinstance(scores, dict) or not isinstance(timing, dict):
        return "its settings, scores and timing must be JSON objects"
    if record.get("method") != method:
        return f"its method is {record.get('method')!r}, the cell's is {method!r}"
    if timing.get("object") != name or timing.get("seed") != seed:
        return f"it is the cell of {timing.get('object')!r} seed {timing.get('seed')!r}, not {name!r} seed {seed}"
    score_at, views = settings.get("score_at"), settings.get("num_views")
    if not isinstance(score_at, list) or not isinstance(views, int):
        return "its settings lack score_at or num_views"
    if get_method(method).fixed_set:
        expected_count = 1
        keys_ok = len(scores) == 1 and all(key.isdigit() for key in scores)
    else:
        expected = sorted(str(k) for k in score_at if isinstance(k, int) and k <= views)
        expected_count, keys_ok = len(expected), sorted(scores) == expected
    if not keys_ok:
        return f"it scores at {sorted(scores)} views, not at the {expected_count} numbers of views it was scored at"
    for views_key, values in scores.items():
        if not isinstance(values, dict) or not values:
            return f"its score at {views_key} views is not a mapping of metrics"
        bad = sorted(metric for metric, value in values.items() if not _finite(value))
        if bad:
            return f"its score at {views_key} views has values that are not finite numbers ({', '.join(bad)})"
    return None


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
