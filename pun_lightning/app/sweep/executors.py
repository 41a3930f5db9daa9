"""Where a wave of sweep jobs runs: in this process, in a local process pool, or as a Slurm job array.

Slurm goes through submitit (``AutoExecutor.map_array``: one array per wave, its logs and pickles in
``out_dir/submitit``); submitit's ``debug`` cluster runs the same submissions in this process, which is
what the tests use. Every submission is appended to ``out_dir/submissions.jsonl`` (wave, job id,
task), so what a rerun submitted again can be read back.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import traceback
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

SUBMISSIONS = "submissions.jsonl"

#: The executors by name: ``local`` (this process, or ``workers`` processes) and ``slurm`` (submitit).
EXECUTORS = ("local", "slurm")
EXECUTOR_KEYS = ("name", "workers", "threads", "parameters", "cluster")


def executor_problem(executor: Any) -> str | None:
    """What is wrong with an ``executor`` mapping, naming the key and value (None: nothing)."""
    name = executor.get("name") if isinstance(executor, dict) else None
    if name not in EXECUTORS:
        return f"executor.name: {name!r} is not one of {list(EXECUTORS)}"
    unknown = sorted(set(executor) - set(EXECUTOR_KEYS))
    if unknown:
        return (f"executor: unknown key(s) {unknown}; expected name, workers and threads (local), "
                "parameters and cluster (slurm)")  # fmt: skip
    for key, what in (("workers", "parallel cells"), ("threads", "threads a cell")):
        value = executor.get(key, 1)
        if not isinstance(value, int) or isinstance(value, bool) or value < 1:
            return f"executor.{key}: {value!r}; expected a positive number of {what}"
    return None


def _limit_threads(threads: int) -> None:
    import torch

    torch.set_num_threads(threads)


def threads_per_worker(executor: dict[str, Any]) -> int | None:
    """The torch threads of each process that runs tasks: ``threads`` when set, else the cores shared
    among local workers (None: this process keeps its own)."""
    if "threads" in executor:
        return executor["threads"]
    if executor["name"] == "local" and executor.get("workers", 1) > 1:
        return max(1, (os.cpu_count() or 1) // executor["workers"])
    return None


def _describe(error: BaseException) -> str:
    return "".join(traceback.format_exception_only(type(error), error)).strip()


def run_wave(
    executor: dict[str, Any],
    function: Callable[[dict], Any],
    tasks: list[dict[str, Any]],
    out: Path,
    wave: str,
    on_done: Callable[[int, Any, str | None], None] | None = None,
) -> list[str | None]:
    """Run ``function`` on every task; returns, per task, None when it finished or the error's text.

    A failing job does not stop the others (its text names the exception; the traceback is printed).
    ``on_done(index, result, error)`` is called as each task ends, in the order they end (local
    workers) or in submission order (this process, submitit)."""
    if not tasks:
        return []
    done = on_done or (lambda index, result, error: None)
    name = executor["name"]
    threads = threads_per_worker(executor)
    if name == "local" and executor.get("workers", 1) == 1:
        if threads is not None:
            _limit_threads(threads)
        errors = []
        for index, task in enumerate(tasks):
            try:
                result, error = function(task), None
            except Exception as failure:  # a failed cell is recorded; the wave goes on
                traceback.print_exc()
                result, error = None, _describe(failure)
            errors.append(error)
            done(index, result, error)
        return errors
    if name == "local":
        context = multiprocessing.get_context("spawn")  # Blender and torch threads do not survive fork
        errors: list[str | None] = [None] * len(tasks)
        with ProcessPoolExecutor(executor["workers"], mp_context=context, initializer=_limit_threads,
                                 initargs=(threads,)) as pool:  # fmt: skip
            futures = {pool.submit(function, task): index for index, task in enumerate(tasks)}
            for future in as_completed(futures):
                index = futures[future]
                result, errors[index] = _outcome(future.result)
                done(index, result, errors[index])
        return errors
    import submitit

    submit = submitit.AutoExecutor(folder=out / "submitit" / "%j", cluster=executor.get("cluster"))
    submit.update_parameters(name=f"{out.name}-{wave}", **executor.get("parameters", {}))
    jobs = submit.map_array(function, tasks)
    with open(out / SUBMISSIONS, "a") as handle:
        for job, task in zip(jobs, tasks, strict=True):
            handle.write(json.dumps({"wave": wave, "job_id": job.job_id, "task": task.get("name")}) + "\n")
    errors = []
    for index, job in enumerate(jobs):
        result, error = _outcome(job.result)
        errors.append(error)
        done(index, result, error)
    return errors


def _outcome(result: Callable[[], Any]) -> tuple[Any, str | None]:
    try:
        return result(), None
    except Exception as error:
        traceback.print_exc()
        return None, _describe(error)
