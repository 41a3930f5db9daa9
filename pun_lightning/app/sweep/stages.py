"""The three kinds of sweep job, each a picklable function of one task dict: generate a dataset,
train a model, evaluate a cell. Each writes its result by ``tmp + rename`` as its last act, so a job
killed at any point leaves either no result (it runs again) or a whole one (it is skipped).

Tasks are plain dicts (paths and values), so the same functions run in this process, in a local
process pool and in a Slurm job through submitit.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Any

from pun_lightning.formats import records
from pun_lightning.formats.records import write_json_atomic
from pun_lightning.settings import check_keys

#: The result file of each job kind, in its folder.
DATASET_DONE = "manifest.json"  # written by generate once every chunk is verified
MODEL_DONE = "model.json"
CELL_DONE = "result.json"


def read_record(path: Path) -> dict[str, Any] | None:
    """A finished model's or cell's record (``model.json``, ``result.json``); None when there is none.

    An unreadable one (cut or edited outside the sweep) is set aside as ``<name>.corrupt`` and the job
    counts as unfinished, so the next ``run`` makes it again (``pun_lightning.formats.records``)."""
    return records.read_record(path, "sweep", "`sweep run` makes it again")


def run_dataset(task: dict[str, Any]) -> str:
    """Generate (or finish) one dataset into ``task["config"]["out_dir"]``; generation resumes by itself."""
    from data_gen.config import config_from_dict
    from data_gen.generate import generate

    out = Path(task["config"]["out_dir"])
    if (out / DATASET_DONE).is_file():
        return str(out)
    out.mkdir(parents=True, exist_ok=True)
    (out.parent / f"{out.name}.yaml").write_text(json.dumps(task["config"], indent=2))  # what it was made from
    generate(config_from_dict(task["config"]), workers=task["workers"], progress=False)
    return str(out)


def _fit_args(task: dict[str, Any]) -> list[str]:
    args = ["--config", task["fit"]]
    if task["data_root"] is not None:
        args += ["--data.root", task["data_root"], "--data.generate_config=null"]
    # A string goes as it is: jsonargparse keeps the quotes of a JSON string for a str parameter
    # (--data.metric='"ssim"' is the metric '"ssim"'); numbers, lists and mappings go as JSON.
    for key, value in task["overrides"].items():
        args.append(f"--{key}={value if isinstance(value, str) else json.dumps(value)}")
    return args


def run_model(task: dict[str, Any]) -> str:
    """Train (or resume) one model in ``task["dir"]``; writes ``model.json`` with its checkpoint.

    The fit always passes ``--ckpt_path last``: a fit killed earlier continues from its ``last.ckpt``
    (``pun_lightning.app.resume``), and a first one starts a new run.
    """
    from pun_lightning.app.resume import latest_last_checkpoint
    from pun_lightning.app.train import main

    out = Path(task["dir"])
    if read_record(out / MODEL_DONE) is not None:
        return str(out)
    out.mkdir(parents=True, exist_ok=True)
    if task["wandb"] is not None:
        logger = [
            f"--trainer.logger.init_args.save_dir={out}",
            f"--trainer.logger.init_args.group={task['wandb']}",
            f"--trainer.logger.init_args.name={out.name}",
            "--trainer.logger.init_args.job_type=fit",
        ]
    else:
        logger = ["--trainer.logger=false"]
    started = time.perf_counter()
    try:
        main(["fit", *_fit_args(task), f"--trainer.default_root_dir={out}", *logger, "--ckpt_path=last"])
    finally:
        _finish_wandb()  # else the next fit in this process logs into this fit's W&B run
    checkpoint = latest_last_checkpoint([out])
    if checkpoint is None:
        raise RuntimeError(
            f"{out}: the fit finished without a last.ckpt (the fit config needs a ModelCheckpoint with save_last)"
        )
    record = {"ckpt": str(checkpoint), "overrides": task["overrides"], "fit_s": time.perf_counter() - started}
    if task["test"]:
        cli = main(
            [
                "test",
                *_fit_args(task),
                f"--trainer.default_root_dir={out}",
                "--trainer.logger=false",
                f"--ckpt_path={checkpoint}",
            ]
        )
        record["test"] = {key: float(value) for key, value in cli.trainer.callback_metrics.items()}
    write_json_atomic(out / MODEL_DONE, record)
    return str(out)


def _finish_wandb() -> None:
    """End the W&B run a fit's WandbLogger left open. Lightning's logger reuses ``wandb.run`` when one
    exists, so without this every later fit in the process (in-process and debug executors) would log
    into the first fit's run and folder."""

    wandb = sys.modules.get("wandb")  # imported only if a logger used it
    if wandb is not None and wandb.run is not None:
        wandb.finish()


def run_cell(task: dict[str, Any]) -> str:
    """Evaluate one cell into ``task["dir"]/evaluate``; writes ``result.json`` with every score row."""
    from pun_lightning.app.evaluate import EvaluateConfig, evaluate

    out = Path(task["dir"])
    if read_record(out / CELL_DONE) is not None:
        return str(out)
    settings = dict(task["evaluate"])
    if task["model_dir"] is not None:
        model = read_record(Path(task["model_dir"]) / MODEL_DONE)
        if model is None:
            raise ValueError(f"{task['model_dir']}: its model is not finished (no readable {MODEL_DONE})")
        settings["ckpt"] = model["ckpt"]
    settings["out_dir"] = str(out / "evaluate")
    check_keys(EvaluateConfig, settings, task["evaluate_path"])
    config = EvaluateConfig(**settings)
    started = time.perf_counter()
    result = evaluate(config, progress=False)
    if config.suites is not None:
        rows = [{**row, "suite": name} for name, part in result["suites"].items() for row in part["rows"]]
    else:
        rows = result["rows"]
    record = {
        "overrides": task["overrides"],
        "ckpt": settings.get("ckpt"),
        "num_views": config.num_views,
        "methods": config.methods,
        "rows": rows,
        "failures": result["failures"],
        "evaluate_s": time.perf_counter() - started,
    }
    if task["wandb"] is not None:
        _log_cell(out, task, record)
    write_json_atomic(out / CELL_DONE, record)
    return str(out)


def _log_cell(out: Path, task: dict[str, Any], record: dict[str, Any]) -> None:
    """One offline W&B run per cell, grouped by the sweep: its overrides as config, its 20-view means as summary."""
    import numpy as np
    import wandb

    summary: dict[str, float] = {}
    for method in record["methods"]:
        rows = [row for row in record["rows"] if row["method"] == method]
        if not rows:
            continue
        views = max(row["views"] for row in rows)
        for column in ("psnr", "ssim", "mse", "vis", "vis_a", "cr"):
            values = [row[column] for row in rows if row["views"] == views and column in row]
            if values:
                summary[f"{method}/{column}@{views}"] = float(np.mean(values))
    run = wandb.init(
        project="pun-lightning",
        group=task["wandb"],
        name=out.name,
        job_type="evaluate",
        config=task["overrides"],
        dir=str(out),
        mode="offline",
        reinit="create_new",
    )
    try:
        run.summary.update(summary)
    finally:
        run.finish()
