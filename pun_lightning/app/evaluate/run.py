"""The active-view-selection benchmark: methods × objects × seeds → selection logs, scores, tables, a figure.

    python -m pun_lightning evaluate --config configs/avs/quickstart.yaml

For every object (a view bank, or a mesh file rendered on demand), seed and method: select
``num_views`` views (``rollout``; all methods of one object and seed share the candidates and the
first view), write the selection log, and score the first ``k`` views for every ``k`` in
``score_at`` (``Scorer``). With ``logs``, existing logs are scored instead of selecting again.

Outputs in ``out_dir``: ``logs/*.json``; ``scores.csv`` (one row per object, method, seed and
``k``); ``table.csv`` and ``table.md`` (at ``num_views``: the mean over objects of each object's mean over
seeds ± the std over seeds of the per-seed mean over the objects with every seed, the paper's
columns; ``all-eval`` at its 40 views); ``wins.md`` (wins, ties and losses of
each method against ``random`` and ``uniform`` on the same object and seed, and the mean
difference with a bootstrap interval over objects); ``timing.md`` (per method:
selection compute, rendering, inference, retraining, peak RAM, GPU memory on a GPU);
``metric_vs_views.png``.

With ``suites`` (the paper's protocol: NUM-inst on the ``test`` split's objects, NUM-cat on the
held-out categories), each named object set runs in turn into ``out_dir/<suite>/`` with the same
methods and settings, and ``out_dir/protocol.md`` gathers the tables at ``num_views``, the paired
differences against random, uniform and the upper bound, and the speed ratios, next to the paper's
numbers (``pun_lightning/resources/paper/table1.json``).
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

from pun_lightning.app.evaluate.cells import CELLS, claim_path, read_cell, scored_objects
from pun_lightning.app.evaluate.config import EvaluateConfig
from pun_lightning.app.evaluate.objects import environments
from pun_lightning.app.evaluate.tasks import CLAIMED, FAILED, close_objects, parts_for, score_cell
from pun_lightning.app.parts import mesh_object_scale, training_objects
from pun_lightning.app.reports import write_protocol, write_reports
from pun_lightning.app.sweep.executors import SUBMISSIONS, run_wave
from pun_lightning.avs.methods import get_method
from pun_lightning.avs.rollout import log_name
from pun_lightning.devices import require_device
from pun_lightning.formats.records import claim_output
from pun_lightning.formats.shards import file_sha256

#: What evaluate writes in its ``out_dir`` (``formats.records.claim_output``: a folder written before the
#: marker is adopted when it holds only these).
EVALUATE_OUTPUTS = frozenset({"logs", CELLS, "scores.csv", "table.csv", "table.md", "wins.md", "timing.md",
                              "metric_vs_views.png", "summary.json", "failures.json", SUBMISSIONS,
                              "submitit"})  # fmt: skip


def evaluate(config: EvaluateConfig, progress: bool = True) -> dict[str, Any]:
    """Run the benchmark; returns ``{"table": ..., "rows": ..., "timing": ...}`` and writes the files.

    With ``suites``: ``{"suites": {name: result}, "rows": ..., "failures": ...}``, and protocol.md.
    The recipe: resolve the parts (``tasks.parts_for``), plan the cells (``plan``), score the unfinished
    ones on the config's executor (``Progress``, one ``tasks.score_cell`` each), then the reports."""
    if config.executor["name"] == "local":  # a Slurm array's device is its nodes', checked where it runs
        require_device(config.radiance_field.device, "radiance_field.device")
    if config.suites is not None:
        # its own: the suites' folders and protocol.md (a folder with other files is refused, never written);
        # checked first, marked once the suites' own checks (the checkpoint) have passed
        owned = {"folder": Path(config.out_dir), "producer": "evaluate", "names": {*config.suites, "protocol.md"},
                 "earlier": any((Path(config.out_dir) / name).is_dir() for name in config.suites)}  # fmt: skip
        claim_output(**owned, mark=False)
        results = {}
        for name in config.suites:
            if progress:
                print(f"suite {name}", flush=True)
            results[name] = evaluate(config.suite(name), progress)
        claim_output(**{**owned, "earlier": True})
        write_protocol(Path(config.out_dir), results, config.backbone, config.seeds, config.num_views,
                       config.num_candidates)  # fmt: skip
        return {"suites": results, "rows": [row for result in results.values() for row in result["rows"]],
                "failures": [{**failure, "suite": name} for name, result in results.items()
                             for failure in result["failures"]],
                "pending": [{**cell, "suite": name} for name, result in results.items()
                            for cell in result["pending"]]}  # fmt: skip
    out = Path(config.out_dir)
    planning = config
    if config.executor["name"] != "local" and config.radiance_field.device != "cpu":
        # a Slurm array's cells load the model on their nodes' device; this process (a login node, often
        # without a GPU) only plans, so it reads the model on the CPU
        planning = dataclasses.replace(config, radiance_field=dataclasses.replace(config.radiance_field, device="cpu"))
    parts = parts_for(planning, fresh=True)  # the model, loaded once: a local run scores with it too
    trained_on = training_objects(parts.model) if parts.model is not None else None
    if parts.model is not None and trained_on is None:
        print(f"evaluate: the dataset {parts.model.data_hparams.get('root')} that {parts.checkpoint} was fitted on "
              "is not here, so nothing checks that the evaluated objects were not its training objects",
              flush=True)  # fmt: skip
    # after the checkpoint is read (a refused one writes nothing); a folder of a user's files is refused
    claim_output(out, "evaluate", EVALUATE_OUTPUTS, earlier=(out / CELLS).is_dir() or (out / "logs").is_dir())
    (out / "logs").mkdir(parents=True, exist_ok=True)
    failures: list[dict[str, str]] = []
    cells = plan(config, parts, trained_on, failures, progress)
    todo = [cell for cell in cells if cell["record"] is None and not config.scored_only]
    for cell in todo:
        cell["todo"] = True
    if progress and cells:
        print(f"evaluate: {len(cells)} cells, {len(cells) - len(todo)} already scored, {len(todo)} to score "
              f"({_where(config.executor)})", flush=True)  # fmt: skip
    Progress(cells, todo, config, progress).run()
    broken = [cell for cell in todo if cell.get("error") is not None]
    if broken:  # bad input or a bug, not a failed fit: the run stops, keeping every cell that finished
        close_objects()
        cell = broken[0]
        more = f" (and {len(broken) - 1} more cells)" if len(broken) > 1 else ""
        raise ValueError(f"{cell['object']} seed {cell['seed']} {cell['method']}: {cell['error']}{more}")
    rows: list[dict[str, Any]] = []
    timing: dict[str, list[dict[str, float]]] = defaultdict(list)
    pending: list[dict[str, Any]] = []  # the cells scored_only left unscored, or that another run holds
    for cell in cells:
        key = {"object": cell["object"], "method": cell["method"], "seed": cell["seed"]}
        record = cell["record"] or (read_cell(Path(cell["cell"]), cell["settings"], cell["method"], cell["object"],
                                              cell["seed"]) if cell.get("todo") else None)  # fmt: skip
        if record is None:
            if cell.get("failed") is not None:
                failures.append({**key, "reason": cell["failed"]})
            else:
                pending.append(key)
            continue
        for k, values in record["scores"].items():
            rows.append({**key, "views": int(k), **values})
        timing[cell["method"]].append(record["timing"])
    close_objects()
    return write_reports(out, rows, timing, config.methods, config.all_seeds(), config.backbone, failures, pending)


def plan(config: EvaluateConfig, parts, trained_on, failures: list[dict[str, str]],
         progress: bool = True) -> list[dict[str, Any]]:  # fmt: skip
    """Every cell of the run, in the order of the reports (objects, then seeds, then methods), each a
    task for ``tasks.score_cell`` with its settings and its record when ``resume`` keeps one. The banks
    a bank config names are rendered first (once, here); an object that cannot be opened is appended
    to ``failures`` and left out; a training object of the model stops the run before anything runs."""
    out = Path(config.out_dir)
    checkpoint_sha256 = file_sha256(parts.checkpoint) if parts.checkpoint else None
    scale = mesh_object_scale(parts.data_hparams, config.object_scale)
    if config.scored_only and not (config.banks is not None and Path(config.banks).is_dir()):
        # the report of cells scored elsewhere: their records name the objects, nothing is opened
        objects = [(name, None, None) for name in scored_objects(out, config.max_objects)]
    else:
        objects = [(env.name, path, env.object_scale) for path, env in environments(config, failures, scale, progress)]
    cells = []
    for position, (name, path, object_scale) in enumerate(objects):
        if trained_on is not None and name in trained_on[0]:
            raise ValueError(
                f"{name} is a training object of {parts.checkpoint} (the train split of {trained_on[1]}): "
                "a score on it measures memory, not selection; evaluate on val, test or held-out objects "
                "(the bank config's split)"
            )
        for seed in config.all_seeds():
            for spec in config.methods:
                if position >= config.max_objects_per_method.get(spec, position + 1):
                    continue
                if seed not in config.method_seeds(spec):
                    continue
                log = out / "logs" / log_name(name, spec, seed)
                cell = out / CELLS / log.name
                settings = config.cell_settings(spec, checkpoint_sha256)
                record = read_cell(cell, settings, spec, name, seed) if config.resume else None
                cells.append({"config": config, "object": name, "path": None if path is None else str(path),
                              "object_scale": scale if object_scale is None else object_scale, "method": spec,
                              "seed": seed, "settings": settings, "cell": str(cell), "log": str(log),
                              "record": record, "name": log.stem})  # fmt: skip
    return cells


class Progress:
    """Runs the cells to score through the config's executor and says how far it is: each finished
    cell's scores, and the totals across workers (done, running, failed, left, an estimate of the rest)."""

    def __init__(self, cells: list[dict[str, Any]], todo: list[dict[str, Any]], config: EvaluateConfig,
                 progress: bool) -> None:  # fmt: skip
        self.cells, self.todo, self.config, self.progress = cells, todo, config, progress
        self.done = self.failed = self.elsewhere = 0
        self.started = time.perf_counter()

    def run(self) -> None:
        # the cells that retrain a field after every view take the longest: started first, they do not
        # leave one worker busy at the end (the order of the reports is the plan's, not this one)
        order = sorted(
            range(len(self.todo)), key=lambda i: get_method(self.todo[i]["method"]).needs not in ("backbone", "truth")
        )
        self.todo = [self.todo[i] for i in order]
        tasks = [{key: value for key, value in cell.items() if key not in ("record", "todo")} for cell in self.todo]
        run_wave(self.config.executor, score_cell, tasks, Path(self.config.out_dir), "evaluate", self.finished)

    def finished(self, index: int, result: str | None, error: str | None) -> None:
        cell = self.todo[index]
        cell["error"] = error
        if isinstance(result, tuple | list) and result[0] == FAILED:
            cell["failed"] = result[1]
        if error is not None or cell.get("failed") is not None:
            self.failed += 1
            print(f"{cell['object']} seed {cell['seed']} {cell['method']}: failed ({cell.get('failed') or error})",
                  flush=True)  # fmt: skip
        elif result == CLAIMED:
            self.elsewhere += 1
            print(f"{cell['object']} seed {cell['seed']} {cell['method']}: claimed by another task "
                  f"({claim_path(Path(cell['cell']))}); left to it", flush=True)  # fmt: skip
        else:
            self.done += 1
        if not self.progress or error is not None or cell.get("failed") is not None or result == CLAIMED:
            return
        record = json.loads(Path(cell["cell"]).read_text())
        scores = {int(k): values for k, values in record["scores"].items()}
        at, elapsed = scores[max(scores)], time.perf_counter() - self.started
        ended = self.done + self.failed + self.elsewhere
        left = len(self.todo) - ended
        workers = self.config.executor.get("workers", 1) if self.config.executor["name"] == "local" else 1
        eta = f", about {elapsed / ended * left / 60:.0f} min left" if left else ""
        print(
            f"{cell['object']} seed {cell['seed']} {cell['method']:>24}: {max(scores)} views  PSNR {at['psnr']:.2f}  "
            f"Vis {at['vis']:.3f}  select {record['timing']['total_s']:.2f}s  score "
            f"{record['timing']['score_s']:.2f}s [{elapsed:.0f}s; cells {self.done} done, "
            f"{min(workers, left)} running, {self.failed} failed, {left} left{eta}]",
            flush=True,
        )


def _where(executor: dict[str, Any]) -> str:
    if executor["name"] == "slurm":
        return "as a Slurm array through submitit" + (f" ({executor['cluster']})" if executor.get("cluster") else "")
    workers = executor.get("workers", 1)
    return "in this process" if workers == 1 else f"on {workers} local worker processes"
