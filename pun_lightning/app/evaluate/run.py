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

import time
from collections import defaultdict
from pathlib import Path
from typing import Any

from pun_lightning.app.evaluate.cells import CELLS, cell_record, read_cell, scored_objects
from pun_lightning.app.evaluate.config import EvaluateConfig
from pun_lightning.app.evaluate.objects import environments
from pun_lightning.app.parts import mesh_object_scale, selection_parts, training_objects
from pun_lightning.app.reports import write_protocol, write_reports
from pun_lightning.avs.backbones import get_backbone, make_backbone
from pun_lightning.avs.nerfstudio import NerfstudioError
from pun_lightning.avs.radiance_field import RadianceFieldError
from pun_lightning.avs.rollout import SelectionLog, log_name, select_and_score
from pun_lightning.avs.scoring import Scorer
from pun_lightning.formats.records import write_json_atomic
from pun_lightning.formats.shards import file_sha256
from pun_lightning.metrics import ImageMetrics


def evaluate(config: EvaluateConfig, progress: bool = True) -> dict[str, Any]:
    """Run the benchmark; returns ``{"table": ..., "rows": ..., "timing": ...}`` and writes the files.

    With ``suites``: ``{"suites": {name: result}, "rows": ..., "failures": ...}``, and protocol.md.
    The recipe: resolve the parts (``selection_parts``), then per object a scorer and per seed and
    method one ``select_and_score``, then the reports."""
    if config.suites is not None:
        results = {}
        for name in config.suites:
            if progress:
                print(f"suite {name}", flush=True)
            results[name] = evaluate(config.suite(name), progress)
        write_protocol(Path(config.out_dir), results, config.backbone, config.seeds, config.num_views,
                       config.num_candidates)  # fmt: skip
        return {"suites": results, "rows": [row for result in results.values() for row in result["rows"]],
                "failures": [{**failure, "suite": name} for name, result in results.items()
                             for failure in result["failures"]],
                "pending": [{**cell, "suite": name} for name, result in results.items()
                            for cell in result["pending"]]}  # fmt: skip
    out = Path(config.out_dir)
    parts = selection_parts([] if config.logs is not None else config.methods, config.ckpt, policy=config.policy,
                            radiance_field=config.radiance_field, oracle_nside=config.oracle_nside,
                            lpips_weights=config.lpips_weights, fuse_cpu=config.fuse_cpu)  # fmt: skip
    trained_on = training_objects(parts.model) if parts.model is not None else None
    if parts.model is not None and trained_on is None:
        print(f"evaluate: the dataset {parts.model.data_hparams.get('root')} that {parts.checkpoint} was fitted on "
              "is not here, so nothing checks that the evaluated objects were not its training objects",
              flush=True)  # fmt: skip
    (out / "logs").mkdir(parents=True, exist_ok=True)  # after the checkpoint is read: a refused one writes nothing
    checkpoint_sha256 = file_sha256(parts.checkpoint) if parts.checkpoint else None
    image_metrics = ImageMetrics(config.lpips_weights, config.lpips_alex_weights)
    rows: list[dict[str, Any]] = []
    timing: dict[str, list[dict[str, float]]] = defaultdict(list)
    failures: list[dict[str, str]] = []
    pending: list[dict[str, Any]] = []  # the cells scored_only left unscored
    started = time.perf_counter()
    if config.scored_only and not (config.banks is not None and Path(config.banks).is_dir()):
        # the report of cells scored elsewhere: their records name the objects, nothing is opened
        objects = ((name, None) for name in scored_objects(out, config.max_objects))
    else:
        scale = mesh_object_scale(parts.data_hparams, config.object_scale)
        objects = ((env.name, env) for env in environments(config, failures, scale, progress))
    for position, (name, env) in enumerate(objects):
        if trained_on is not None and name in trained_on[0]:
            raise ValueError(
                f"{name} is a training object of {parts.checkpoint} (the train split of {trained_on[1]}): "
                "a score on it measures memory, not selection; evaluate on val, test or held-out objects "
                "(the bank config's split)"
            )
        scorer = env_parts = None  # made for the first cell scored here (none with scored_only)
        for seed in config.all_seeds():
            for spec in config.methods:
                if position >= config.max_objects_per_method.get(spec, position + 1):
                    continue
                if seed not in config.method_seeds(spec):
                    continue
                path = out / "logs" / log_name(name, spec, seed)
                cell = out / CELLS / path.name
                settings = config.cell_settings(spec, checkpoint_sha256)
                record = read_cell(cell, settings) if config.resume else None
                if record is None and config.scored_only:
                    pending.append({"object": name, "method": spec, "seed": seed})
                    continue
                if record is None:
                    if scorer is None:
                        scorer = scorer_for(config, env, image_metrics)
                        env_parts = parts.at_scale(env.object_scale)  # the scale sizes the retrained field's box
                    try:
                        logged = SelectionLog.load(Path(config.logs) / path.name) if config.logs is not None else None
                        run = select_and_score(env, scorer, spec, env_parts, config.num_views, seed,
                                               config.num_candidates, settings["score_at"], log=logged)  # fmt: skip
                        if logged is None:
                            run.log.save(path)
                    except (RadianceFieldError, NerfstudioError) as error:  # this cell has no score; the others go on
                        print(f"{name} seed {seed} {spec}: failed ({error})", flush=True)
                        failures.append({"object": name, "method": spec, "seed": seed, "reason": str(error)})
                        continue
                    record = cell_record(spec, settings, run, name, seed)
                    write_json_atomic(cell, record, indent=1)
                scores = {int(k): values for k, values in record["scores"].items()}
                for k, values in scores.items():
                    rows.append({"object": name, "method": spec, "seed": seed, "views": k, **values})
                timing[spec].append(record["timing"])
                if progress:
                    at = scores[max(scores)]
                    print(
                        f"{name} seed {seed} {spec:>24}: {max(scores)} views  PSNR {at['psnr']:.2f}  "
                        f"Vis {at['vis']:.3f}  select {record['timing']['total_s']:.2f}s  score "
                        f"{record['timing']['score_s']:.2f}s [{time.perf_counter() - started:.0f}s]",
                        flush=True,
                    )
    return write_reports(out, rows, timing, config.methods, config.all_seeds(), config.backbone, failures, pending)


def scorer_for(config: EvaluateConfig, env, image_metrics: ImageMetrics) -> Scorer:
    """The scorer of one object: its evaluation views and mesh, the config's backbone at its scale."""
    # the backbone's settings are the config key its entry names (radiance_field, nerfstudio), if any
    settings = getattr(config, get_backbone(config.backbone).key, None)
    backbone = make_backbone(config.backbone, settings, env.object_scale)
    return Scorer(env.eval_views(), *env.mesh(), backbone=backbone, metrics=image_metrics,
                  surface_samples=config.surface_samples, cr_threshold=config.cr_threshold,
                  coverage_px=config.coverage_px)  # fmt: skip
