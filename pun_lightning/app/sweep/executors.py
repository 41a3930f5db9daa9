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
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

SUBMISSIONS = "submissions.jsonl"


def _limit_threads(threads: int) -> None:
    import torch

    torch.set_num_threads(threads)


def _describe(error: BaseException) -> str:
    return "".join(traceback.format_exception_only(type(error), error)).strip()


def run_wave(
    executor: dict[str, Any], function: Callable[[dict], str], tasks: list[dict[str, Any]], out: Path, wave: str
) -> list[str | None]:
    """Run ``function`` on every task; returns, per task, None when it finished or the error's text.

    A failing job does not stop the others (its text names the exception; the traceback is printed)."""
    if not tasks:
        return []
    name = executor["name"]
    if name == "local" and executor.get("workers", 1) == 1:
        errors = []
        for task in tasks:
            try:
                function(task)
                errors.append(None)
            except Exception as error:  # a failed cell is recorded; the wave goes on
                traceback.print_exc()
                errors.append(_describe(error))
        return errors
    if name == "local":
        workers = executor["workers"]
        threads = max(1, (os.cpu_count() or 1) // workers)
        context = multiprocessing.get_context("spawn")  # Blender and torch threads do not survive fork
        with ProcessPoolExecutor(workers, mp_context=context, initializer=_limit_threads, initargs=(threads,)) as pool:
            futures = [pool.submit(function, task) for task in tasks]
            return [_outcome(future.result) for future in futures]
    import submitit

    submit = submitit.AutoExecutor(folder=out / "submitit" / "%j", cluster=executor.get("cluster"))
    submit.update_parameters(name=f"{out.name}-{wave}", **executor.get("parameters", {}))
    jobs = submit.map_array(function, tasks)
    with open(out / SUBMISSIONS, "a") as handle:
        for job, task in zip(jobs, tasks, strict=True):
            handle.write(json.dumps({"wave": wave, "job_id": job.job_id, "task": task.get("name")}) + "\n")
    return [_outcome(job.result) for job in jobs]


def _outcome(result: Callable[[], Any]) -> str | None:
    try:
        result()
        return None
    except Exception as error:
        traceback.print_exc()
        return _describe(error)
