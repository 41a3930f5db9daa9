"""Plan a sweep into its datasets, models and cells, and run what is missing, wave by wave.

    python -m pun_lightning sweep run --config configs/sweeps/threshold.yaml
    python -m pun_lightning sweep status --config configs/sweeps/threshold.yaml
    python -m pun_lightning sweep table --config configs/sweeps/threshold.yaml

The waves: the datasets the unfinished models need, then those models, then the view banks the
unfinished cells evaluate on (rendered once here, so parallel cells never render the same bank), then
the cells. A rerun skips every finished job (its result file exists) and submits only the others;
a model that was killed mid-fit resumes from its ``last.ckpt``. A failed job is listed in
``failures.json`` and its error is written into its own folder (``error.json``; a dataset's beside
it, ``data/<hash>.error.json``); its dependants are not run, the others go on, ``run`` exits 1 and
the table lists the failed cells with their reasons. A rerun runs the failed jobs again.

One sweep per folder: ``run`` holds ``sweep.lock`` (an advisory ``flock``, let go when the process
ends, even killed) while it runs, and refuses a folder whose ``sweep.yaml`` names another sweep
(another ``name``, fit or evaluate config).
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import fcntl
import json
import os
import socket
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import yaml

from pun_lightning.app.sweep.config import (
    SweepConfig,
    SweepError,
    config_text,
    fit_value,
    set_dotted,
    split_overrides,
    stable_hash,
)
from pun_lightning.app.sweep.executors import SUBMISSIONS, run_wave
from pun_lightning.app.sweep.stages import (
    CELL_DONE,
    DATASET_DONE,
    MODEL_DONE,
    read_record,
    run_cell,
    run_dataset,
    run_model,
    write_json_atomic,
)
from pun_lightning.formats.records import FolderNotOwnedError, claim_output, write_text_atomic
from pun_lightning.settings import read_yaml

FAILURES = "failures.json"
ERROR_FILE = "error.json"  # in a failed model's or cell's folder
LOCK_FILE = "sweep.lock"
#: What a sweep writes in its ``out_dir`` (``claim_output``: a folder of an earlier sweep that holds only these
#: is adopted).
SWEEP_OUTPUTS = frozenset({"sweep.yaml", LOCK_FILE, FAILURES, SUBMISSIONS, "data", "models", "cells", "submitit",
                           "table.md", "table.csv", "table.png", "models.md", "models.csv", "models.png"})  # fmt: skip
IDENTITY = ("name", "fit", "evaluate")  # what makes two sweep configs two sweeps, for one folder


@dataclasses.dataclass(frozen=True)
class Cell:
    """One cell: its overrides and the names of its dataset, model and result (None where the sweep has none)."""

    overrides: dict[str, Any]
    data: str | None
    model: str | None
    name: str | None


@dataclasses.dataclass
class Plan:
    config: SweepConfig
    cells: list[Cell]
    datasets: dict[str, dict[str, Any]]  # name → run_dataset task
    models: dict[str, dict[str, Any]]  # name → run_model task
    evaluations: dict[str, dict[str, Any]]  # name → run_cell task

    @property
    def out(self) -> Path:
        return Path(self.config.out_dir)

    def error_path(self, kind: str, name: str) -> Path:
        """Where a failed job's error is recorded."""
        if kind == "data":
            return self.out / "data" / f"{name}.error.json"
        return self.out / kind / name / ERROR_FILE

    def error(self, kind: str, name: str) -> dict[str, Any] | None:
        """The recorded error of a job that failed in the latest run that ran it, else None."""
        path = self.error_path(kind, name)
        return json.loads(path.read_text()) if path.is_file() else None

    def done(self, kind: str, name: str) -> bool:
        if kind == "data":
            return (Path(self.datasets[name]["config"]["out_dir"]) / DATASET_DONE).is_file()
        folder, marker = {"models": ("models", MODEL_DONE), "cells": ("cells", CELL_DONE)}[kind]
        return read_record(self.out / folder / name / marker) is not None


def _uses_wandb_logger(fit: Path) -> bool:
    logger = fit_value(fit, ("trainer", "logger"))
    return isinstance(logger, dict) and "Wandb" in str(logger.get("class_path", ""))


def _check_splits(data: dict[str, Any], overrides: dict[str, Any], test: bool) -> None:
    """Refuse a procedural dataset whose categories get no val objects (every fit validates) or, with
    ``test_after_fit``, no test objects: the split rule gives a 2-instance category 2 / 0 / 0."""
    from data_gen.splits import SplitConfig, split_counts

    objects = data.get("objects") or {}
    count = objects.get("instances_per_category")
    if objects.get("source", "procedural") != "procedural" or not isinstance(count, int):
        return  # a ShapeNet or mesh folder's counts are known only from the files
    train, val, test_count = split_counts(count, SplitConfig(**(data.get("splits") or {})))
    if val == 0 or (test and test_count == 0):
        changed = ", ".join(f"generate.{key}={value}" for key, value in overrides.items()) or "the data config"
        raise SweepError(
            f"sweep: {changed}: {count} instances per category split {train} / {val} / {test_count} into train "
            f"/ val / test, so the fits would have no {'val' if val == 0 else 'test'} objects; use at least 3 "
            "instances per category (or change generate.splits)"
        )


def plan(config: SweepConfig) -> Plan:
    """Every cell of the grid, with the one dataset, model and evaluation task each name stands for."""
    out = Path(config.out_dir)
    generate_path = config.generate_config()
    generate_base = read_yaml(generate_path) if generate_path is not None else None
    fit_text = config_text(Path(config.fit)) if config.fit is not None else None
    evaluate_base = read_yaml(config.evaluate) if config.evaluate is not None else None
    data_root = str(fit_value(Path(config.fit), ("data", "root"))) if config.fit is not None else None
    wandb_fit = config.wandb and config.fit is not None and _uses_wandb_logger(Path(config.fit))
    cells, datasets, models, evaluations = [], {}, {}, {}
    for overrides in config.variants():
        parts = split_overrides({**config.fixed, **overrides})
        data_name = model_name = cell_name = None
        if generate_base is not None:
            resolved = copy.deepcopy(generate_base)
            for key, value in parts["generate"].items():
                resolved = set_dotted(resolved, key, value)
            resolved.pop("out_dir", None)
            if fit_text is not None:
                _check_splits(resolved, parts["generate"], config.test_after_fit)
            data_name = stable_hash(resolved)
            # unchanged (no generate. override, or each equal to the data config's own value), it is the
            # fit config's own dataset (the quickstart's data/quickstart is not made again); changed, it
            # goes into the sweep's folder
            unchanged = resolved == {key: value for key, value in generate_base.items() if key != "out_dir"}
            root = data_root if unchanged else str(out / "data" / data_name)
            datasets[data_name] = {"name": data_name, "workers": config.generate_workers,
                                   "config": {**resolved, "out_dir": root}}  # fmt: skip
        if fit_text is not None:
            model_name = stable_hash({"fit": fit_text, "overrides": parts["fit"], "data": data_name})
            models[model_name] = {
                "name": model_name,
                "fit": config.fit,
                "overrides": parts["fit"],
                "data_root": datasets[data_name]["config"]["out_dir"] if data_name else None,
                "dir": str(out / "models" / model_name),
                "test": config.test_after_fit,
                "wandb": config.name if wandb_fit else None,
                "data": data_name,
            }
        if evaluate_base is not None:
            settings = copy.deepcopy(evaluate_base)
            for key, value in parts["evaluate"].items():
                settings = set_dotted(settings, key, value)
            cell_name = stable_hash(
                {"evaluate": Path(config.evaluate).read_text(), "overrides": parts["evaluate"], "model": model_name}
            )
            evaluations[cell_name] = {
                "name": cell_name,
                "evaluate": settings,
                "evaluate_path": config.evaluate,
                "overrides": overrides,
                "dir": str(out / "cells" / cell_name),
                "model_dir": str(out / "models" / model_name) if model_name else None,
                "wandb": config.name if config.wandb else None,
                "model": model_name,
            }
        cells.append(Cell(overrides, data_name, model_name, cell_name))
    return Plan(config, cells, datasets, models, evaluations)


def _evaluate_config(settings: dict[str, Any]):
    """A cell's ``EvaluateConfig`` (its checkpoint, which the model wave makes, stands in as ``unused``)."""
    from pun_lightning.app.evaluate import EvaluateConfig

    return EvaluateConfig(**{**settings, "ckpt": settings.get("ckpt") or "unused"})


def _prepare_banks(settings: list[dict[str, Any]]) -> None:
    """Render the view banks the evaluations read, once per (folder, bank config, object count)."""
    from pun_lightning.app.evaluate import prepare_banks

    seen = set()
    for entry in settings:
        config = _evaluate_config(entry)
        for suite in [config.suite(name) for name in config.suites] if config.suites else [config]:
            key = (suite.banks, suite.bank_config, suite.max_objects)
            if suite.banks is not None and suite.bank_config is not None and key not in seen:
                seen.add(key)
                prepare_banks(suite, [], progress=False)


@contextlib.contextmanager
def claim(config: SweepConfig) -> Iterator[None]:
    """Hold the sweep's folder for this run: refused (``SweepError``) while another run holds it, or
    when its ``sweep.yaml`` is another sweep's."""
    out = Path(config.out_dir)
    # its own folder: a folder of a user's files is refused, never written into (formats.records.claim_output)
    try:
        claim_output(out, "sweep", SWEEP_OUTPUTS, earlier=(out / "sweep.yaml").is_file() or (out / LOCK_FILE).is_file())
    except FolderNotOwnedError as error:
        raise SweepError(f"sweep: {error}") from None
    with open(out / LOCK_FILE, "a+") as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            lock.seek(0)
            holder = lock.read().strip() or "a process that has not written its name yet"
            raise SweepError(f"sweep: {out} is being written by another sweep run ({holder}; {out / LOCK_FILE}); "
                             "wait for it to end, or give this sweep another out_dir") from None  # fmt: skip
        try:
            recorded = out / "sweep.yaml"
            if recorded.is_file():
                before = yaml.safe_load(recorded.read_text()) or {}
                now = dataclasses.asdict(config)
                differs = [key for key in IDENTITY if before.get(key) != now[key]]
                if differs:
                    theirs = ", ".join(f"{key} {before.get(key)!r}" for key in differs)
                    raise SweepError(f"sweep: {out} holds another sweep ({theirs} in {recorded}; this one has "
                                     f"{', '.join(f'{key} {now[key]!r}' for key in differs)}): give this sweep "
                                     "its own out_dir")  # fmt: skip
            lock.seek(0)
            lock.truncate()
            lock.write(f"pid {os.getpid()} on {socket.gethostname()} since {time.strftime('%Y-%m-%d %H:%M:%S')}")
            lock.flush()
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def run(config: SweepConfig) -> dict[str, Any]:
    """Run every unfinished job; returns ``{"submitted": {wave: [names]}, "failures": [...]}``."""
    with claim(config):
        return _run(config)


def _run(config: SweepConfig) -> dict[str, Any]:
    work = plan(config)
    out = work.out
    write_text_atomic(out / "sweep.yaml", yaml.safe_dump(dataclasses.asdict(config), sort_keys=False))
    failures: list[dict[str, str]] = []
    submitted: dict[str, list[str]] = {}
    pending_cells = [cell for cell in work.cells if cell.name is None or not work.done("cells", cell.name)]
    pending_models = sorted(
        {cell.model for cell in pending_cells if cell.model is not None}
        | {cell.model for cell in work.cells if cell.name is None and cell.model}
    )
    pending_models = [name for name in pending_models if not work.done("models", name)]
    pending_data = sorted({work.models[name]["data"] for name in pending_models if work.models[name]["data"]})
    pending_data = [name for name in pending_data if not work.done("data", name)]
    broken: set[str] = set()

    def wave(kind: str, function, names: list[str], tasks: dict[str, dict[str, Any]]) -> None:
        runnable = [
            name for name in names if tasks[name].get("data") not in broken and tasks[name].get("model") not in broken
        ]
        submitted[kind] = runnable
        print(f"sweep {config.name}: {kind}: {len(runnable)} to run", flush=True)
        errors = run_wave(config.executor, function, [tasks[name] for name in runnable], out, kind)
        for name, error in zip(runnable, errors, strict=True):
            path = work.error_path(kind, name)
            if error is None:
                path.unlink(missing_ok=True)  # an earlier run's failure, run again and finished
                continue
            broken.add(name)
            failure = {"wave": kind, "name": name, "overrides": tasks[name].get("overrides"), "reason": error}
            failures.append(failure)
            path.parent.mkdir(parents=True, exist_ok=True)
            write_json_atomic(path, failure)

    # every cell's evaluate settings are a valid config before the first wave: a bad value (a radiance
    # field setting, a method) used to stop the sweep only once every model had been trained
    for name in [cell.name for cell in pending_cells if cell.name is not None]:
        settings = work.evaluations[name]["evaluate"]
        try:
            _evaluate_config(settings)
        except ValueError as error:
            raise SweepError(f"sweep: {config.evaluate}, cell {work.evaluations[name]['overrides']}: {error}") from None
    wave("data", run_dataset, pending_data, work.datasets)
    wave("models", run_model, pending_models, work.models)
    names = [cell.name for cell in pending_cells if cell.name is not None]
    if names:
        _prepare_banks([work.evaluations[name]["evaluate"] for name in names])
    wave("cells", run_cell, names, work.evaluations)
    if failures:
        write_text_atomic(out / FAILURES, json.dumps(failures, indent=2))
    elif (out / FAILURES).is_file():
        (out / FAILURES).unlink()  # the failures of an earlier run have all been run again
    return {"submitted": submitted, "failures": failures}


def status(config: SweepConfig) -> dict[str, tuple[int, int]]:
    """Finished / total per kind of job."""
    work = plan(config)
    return {
        kind: (sum(work.done(kind, name) for name in tasks), len(tasks))
        for kind, tasks in (("data", work.datasets), ("models", work.models), ("cells", work.evaluations))
    }
