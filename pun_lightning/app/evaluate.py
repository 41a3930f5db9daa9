"""The active-view-selection benchmark: methods × objects × seeds → selection logs, scores, tables, a figure.

    python -m pun_lightning evaluate --config configs/avs/quickstart.yaml

For every object (a view bank, or a mesh file rendered on demand), seed and method: select
``num_views`` views (``rollout``; all methods of one object and seed share the candidates and the
first view), write the selection log, and score the first ``k`` views for every ``k`` in
``score_at`` (``Scorer``). With ``logs``, existing logs are scored instead of selecting again.

Outputs in ``out_dir``: ``logs/*.json``; ``scores.csv`` (one row per object, method, seed and
``k``); ``table.csv`` and ``table.md`` (at ``num_views``: mean ± std over seeds of the per-seed mean
over objects, the paper's columns; ``all-eval`` at its 40 views); ``wins.md`` (wins, ties and losses of
each method against ``random`` and ``uniform`` on the same object and seed, and the mean
difference with a bootstrap interval over objects); ``timing.md`` (per method:
selection compute, rendering, inference, retraining, peak RAM, GPU memory on a GPU);
``metric_vs_views.png``.

With ``suites`` (the paper's protocol: NUM-inst on the ``test`` split's objects, NUM-cat on the
held-out categories), each named object set runs in turn into ``out_dir/<suite>/`` with the same
methods and settings, and ``out_dir/protocol.md`` gathers the tables at ``num_views``, the paired
differences against random, uniform and the upper bound, and the speed ratios, next to the paper's
numbers (``PAPER_PSNR``).
"""

from __future__ import annotations

import csv
import dataclasses
import glob
import json
import os
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from data_gen.bank import bank_config_from_yaml, make_banks
from data_gen.objects.sources import ObjectLoadError
from data_gen.settings import RenderSettings
from pun_lightning.app.environments import BlenderEnvironment
from pun_lightning.app.sources import load_model_umaps, make_oracle, training_objects
from pun_lightning.avs.environment import BankEnvironment
from pun_lightning.avs.nerfstudio import NerfstudioError, nerfstudio_config
from pun_lightning.avs.radiance_field import RadianceFieldError
from pun_lightning.avs.rollout import NUM_CANDIDATES, NUM_VIEWS, SelectionLog, log_name, replay, rollout
from pun_lightning.avs.scoring import BACKBONES, COLUMN_NOTES, HIGHER_IS_BETTER, TABLE_COLUMNS, Scorer, make_backbone
from pun_lightning.avs.selectors import METHODS, make_selector, parse_method
from pun_lightning.formats.banks import BankError, across_categories, find_banks
from pun_lightning.geometry import DEFAULT_OBJECT_SCALE, nside_for_num_anchors
from pun_lightning.geometry.samplers import SamplerName
from pun_lightning.metrics import ImageMetrics
from pun_lightning.plots import new_figure, save_figure

DEFAULT_METHODS = ("pun", "pun-oracle", "random", "uniform", "farthest", "all-eval")


@dataclasses.dataclass(frozen=True)
class EvaluateConfig:
    """An evaluation run; every field is a config key.

    Attributes:
        out_dir: where logs, scores, tables and the figure go.
        ckpt: the UPNet checkpoint of ``pun`` methods; a glob (``runs/quickstart/**/last.ckpt``)
            takes the newest match.
        banks: a folder of view banks (or one bank); mutually exclusive with ``objects``.
        bank_config: a ``python -m data_gen bank`` config run first when ``banks`` has no banks yet.
        objects: mesh files rendered on demand with Blender (``render`` settings).
        render: Blender settings for ``objects`` (those of the model's training data).
        methods: method names (``pun_lightning.avs.selectors``), PUN variants as ``pun:small+all@0.1``.
        seeds: selection seeds (candidates and first view).
        num_views: views per selection.
        num_candidates: candidates per step.
        score_at: numbers of views at which to score.
        max_objects: use at most this many objects, one category at a time (``across_categories``:
            three held-out objects are a car, a chair and a car), whatever else the bank folder holds.
        policy: PUN policy settings every ``pun`` method starts from (``PolicyConfig`` fields).
        oracle_nside: anchors of the oracle's UMaps (default: the model's).
        cr_threshold: completion-ratio distance.
        surface_samples: true-surface points for the mesh metrics.
        coverage_px: rays per image side for Vis and Vis. A. (``Scorer``; null: the views' resolution).
        lpips_weights: local LPIPS-VGG weights (adds the ``lpips`` column).
        lpips_alex_weights: local LPIPS-AlexNet weights (adds ``lpips_alex``, the reference's evaluation LPIPS).
        object_scale: bounding-box diagonal of ``objects`` in the world (the model's data: 2 by default).
        sampler: candidate directions, ``area_uniform`` or the reference's ``polar_uniform``.
        backbone: the reconstruction scored at the evaluation views: ``fused-points`` (the chosen
            views' RGB-D fused and splatted; fast, saturates with many views) or ``radiance-field``
            (a voxel field trained from scratch on the chosen views' colour and alpha,
            ``pun_lightning.avs.radiance_field``) or ``nerfstudio`` (``ns-train`` and ``ns-eval`` of an
            external nerfstudio, the paper's instant-NGP); docs/avs.md compares them.
        radiance_field: ``RadianceFieldConfig`` settings of the radiance field, also used by the
            retraining baselines ``wd`` and ``activenerf``; its box follows ``object_scale``.
        nerfstudio: ``NerfstudioConfig`` settings of ``backbone: nerfstudio`` (an external nerfstudio
            found through ``ns_train`` / ``ns_eval``; ``pun_lightning.avs.nerfstudio``).
        fuse_cpu: run UPNet through oneDNN-fused TorchScript (``ModelUMaps``; about 20 % faster on a CPU).
        logs: a folder of selection logs to score instead of selecting.
        max_objects_per_method: run a method on only its first N objects (``{wd: 1}``: the retraining
            baselines cost minutes an object on a CPU); the table names each method's object count.
        suites: named object sets, each evaluated in turn into ``out_dir/<name>``, with its own
            ``SUITE_KEYS`` (``banks``, ``bank_config``, ``objects``, ``max_objects``) over the top-level
            ones; ``protocol.md`` gathers them (``{num-inst: {banks: ..., bank_config: ...}, num-cat: ...}``).
    """

    out_dir: str = "runs/avs"
    ckpt: str | None = None
    banks: str | None = None
    bank_config: str | None = None
    objects: list[str] | None = None
    render: dict[str, Any] = dataclasses.field(default_factory=dict)
    methods: list[str] = dataclasses.field(default_factory=lambda: list(DEFAULT_METHODS))
    seeds: list[int] = dataclasses.field(default_factory=lambda: [0, 1, 2])
    num_views: int = NUM_VIEWS
    num_candidates: int = NUM_CANDIDATES
    score_at: list[int] = dataclasses.field(default_factory=lambda: [1, 2, 3, 5, 10, 15, 20])
    max_objects: int | None = None
    policy: dict[str, Any] = dataclasses.field(default_factory=dict)
    oracle_nside: int | None = None
    cr_threshold: float = 0.01
    surface_samples: int = 10_000
    coverage_px: int | None = 512
    lpips_weights: str | None = None
    lpips_alex_weights: str | None = None
    object_scale: float = DEFAULT_OBJECT_SCALE
    sampler: SamplerName = "area_uniform"
    backbone: str = "fused-points"
    radiance_field: dict[str, Any] = dataclasses.field(default_factory=dict)
    nerfstudio: dict[str, Any] = dataclasses.field(default_factory=dict)
    fuse_cpu: bool = False
    logs: str | None = None
    max_objects_per_method: dict[str, int] = dataclasses.field(default_factory=dict)
    suites: dict[str, dict[str, Any]] | None = None

    def __post_init__(self) -> None:
        for spec in self.methods:
            parse_method(spec)
        for spec, count in self.max_objects_per_method.items():
            if spec not in self.methods:
                raise ValueError(f"max_objects_per_method: {spec!r} is not one of the methods {self.methods}")
            if not isinstance(count, int) or count < 1:
                raise ValueError(f"max_objects_per_method: {spec}: {count!r} is not a positive object count")
        if self.suites is not None:
            if not self.suites:
                raise ValueError("suites: empty; name at least one object set, or leave suites out")
            for name, keys in self.suites.items():
                if not isinstance(keys, dict):
                    raise ValueError(f"suites: {name}: expected a mapping of {list(SUITE_KEYS)}, got {keys!r}")
                unknown = sorted(set(keys) - set(SUITE_KEYS))
                if unknown:
                    raise ValueError(f"suites: {name}: unknown key(s) {unknown}; a suite sets {list(SUITE_KEYS)}")
                self.suite(name)  # its object set must be valid on its own
            return
        if (self.banks is None) == (self.objects is None):
            raise ValueError("evaluate: set exactly one of banks (view bank folder) and objects (mesh files)")
        if any(parse_method(spec)[0] == "pun" for spec in self.methods) and self.ckpt is None and self.logs is None:
            raise ValueError("evaluate: methods include pun but ckpt is not set")
        if self.backbone not in BACKBONES:
            raise ValueError(f"evaluate: backbone {self.backbone!r} is not one of {list(BACKBONES)}")
        make_backbone("radiance-field", self.radiance_field, self.object_scale)  # unknown keys fail here
        nerfstudio_config(self.nerfstudio)
        if self.backbone == "nerfstudio":
            make_backbone("nerfstudio", self.nerfstudio)  # its commands must exist before anything runs
        if self.coverage_px is not None and self.coverage_px < 1:
            raise ValueError(f"evaluate: coverage_px must be a positive pixel count or null, got {self.coverage_px}")

    def suite(self, name: str) -> EvaluateConfig:
        """The config of one suite: its keys over the top-level ones, output in ``out_dir/<name>``."""
        keys = self.suites[name]
        objects = {"banks": None, "bank_config": None, "objects": None} if {"banks", "objects"} & set(keys) else {}
        return dataclasses.replace(self, suites=None, out_dir=str(Path(self.out_dir) / name), **{**objects, **keys})


#: What a suite may set; everything else is shared by all suites of a run.
SUITE_KEYS = ("banks", "bank_config", "objects", "max_objects")


def resolve_checkpoint(pattern: str) -> str:
    """The newest file matching ``pattern`` (a path or a glob)."""
    matches = [path for path in glob.glob(pattern, recursive=True) if os.path.isfile(path)]
    if not matches:
        raise FileNotFoundError(f"ckpt: nothing matches {pattern!r} (train first: python -m pun_lightning fit ...)")
    return max(matches, key=os.path.getmtime)


def prepare_banks(config: EvaluateConfig, failures: list[dict[str, str]], progress: bool = True) -> None:
    """Render the view banks of ``bank_config`` into ``banks`` that are missing (objects that fail are
    appended to ``failures``); nothing without a ``bank_config``.

    Every run, not only when the folder is missing: make_banks keeps the complete banks made with these
    settings and renders the missing ones, so an interrupted bank run is completed (it used to be taken
    as done, and evaluate scored the banks that happened to exist)."""
    if config.banks is None or config.bank_config is None:
        return
    bank_config = bank_config_from_yaml(config.bank_config, out_dir=config.banks)
    if config.max_objects is not None:  # render only what is used
        limits = [n for n in (bank_config.max_objects, config.max_objects) if n is not None]
        bank_config = dataclasses.replace(bank_config, max_objects=min(limits))
    index = make_banks(bank_config, progress=progress)
    failures.extend({"object": failure["object"], "reason": f"bank: {failure['reason']}"}
                    for failure in index["failures"])  # fmt: skip


def _environments(config: EvaluateConfig, failures: list[dict[str, str]], progress: bool = True):
    """The objects' environments; one that cannot be opened (a broken bank or mesh) is appended to
    ``failures`` with the reason, and the run goes on with the next."""
    if config.banks is not None:
        root = Path(config.banks)
        prepare_banks(config, failures, progress)
        banks = {path.name: path for path in find_banks(root)}
        targets = [banks[name] for name in across_categories(list(banks))][: config.max_objects]
    else:
        targets = [Path(path) for path in config.objects[: config.max_objects]]
    for path in targets:
        try:
            if config.banks is not None:
                env = BankEnvironment(path, config.sampler)
            else:
                env = BlenderEnvironment(path, RenderSettings(**config.render), sampler=config.sampler,
                                         object_scale=config.object_scale)  # fmt: skip
        except (BankError, ObjectLoadError, FileNotFoundError) as error:
            print(f"{path}: skipped ({error})", flush=True)
            failures.append({"object": str(path), "reason": str(error)})
            continue
        try:
            yield env
        finally:
            env.close()


def evaluate(config: EvaluateConfig, progress: bool = True) -> dict[str, Any]:
    """Run the benchmark; returns ``{"table": ..., "rows": ..., "timing": ...}`` and writes the files.

    With ``suites``: ``{"suites": {name: result}, "rows": ..., "failures": ...}``, and protocol.md."""
    if config.suites is not None:
        results = {}
        for name in config.suites:
            if progress:
                print(f"suite {name}", flush=True)
            results[name] = evaluate(config.suite(name), progress)
        write_protocol(Path(config.out_dir), results, config)
        return {"suites": results, "rows": [row for result in results.values() for row in result["rows"]],
                "failures": [{**failure, "suite": name} for name, result in results.items()
                             for failure in result["failures"]]}  # fmt: skip
    out = Path(config.out_dir)
    model = None
    checkpoint = None
    trained_on = None
    if config.logs is None and any(parse_method(spec)[0] == "pun" for spec in config.methods):
        checkpoint = resolve_checkpoint(config.ckpt)
        model = load_model_umaps(checkpoint, fuse_cpu=config.fuse_cpu)
        trained_on = training_objects(model)
        if trained_on is None:
            print(
                f"evaluate: the dataset {model.data_hparams.get('root')} that {checkpoint} was fitted on is not "
                "here, so nothing checks that the evaluated objects were not its training objects",
                flush=True,
            )
    (out / "logs").mkdir(parents=True, exist_ok=True)  # after the checkpoint is read: a refused one writes nothing
    metric = model.metric if model is not None else config.policy.get("metric", "psnr")
    nside = config.oracle_nside or (nside_for_num_anchors(model.num_anchors) if model is not None else 2)
    oracle = make_oracle(metric, nside, lpips_weights=config.lpips_weights)
    image_metrics = ImageMetrics(config.lpips_weights, config.lpips_alex_weights)
    rows: list[dict[str, Any]] = []
    timing: dict[str, list[dict[str, float]]] = defaultdict(list)
    failures: list[dict[str, str]] = []
    started = time.perf_counter()
    field_config = make_backbone("radiance-field", config.radiance_field, config.object_scale).config
    for position, env in enumerate(_environments(config, failures, progress)):
        if trained_on is not None and env.name in trained_on[0]:
            raise ValueError(
                f"{env.name} is a training object of {checkpoint} (the train split of {trained_on[1]}): "
                "a score on it measures memory, not selection; evaluate on val, test or held-out objects "
                "(the bank config's split)"
            )
        settings = {"radiance-field": config.radiance_field, "nerfstudio": config.nerfstudio}.get(config.backbone, {})
        backbone = make_backbone(config.backbone, settings, config.object_scale)
        scorer = Scorer(env.eval_views(), *env.mesh(), backbone=backbone, metrics=image_metrics,
                        surface_samples=config.surface_samples, cr_threshold=config.cr_threshold,
                        coverage_px=config.coverage_px)  # fmt: skip
        for seed in config.seeds:
            for spec in config.methods:
                if position >= config.max_objects_per_method.get(spec, position + 1):
                    continue
                path = out / "logs" / log_name(env.name, spec, seed)
                try:
                    if config.logs is not None:
                        log = SelectionLog.load(Path(config.logs) / path.name)
                        views = replay(log, env)
                    else:
                        selector = make_selector(spec, model, oracle, config.policy, field_config)
                        log, views = rollout(env, selector, config.num_views, seed, config.num_candidates)
                        log.checkpoint = checkpoint if parse_method(spec)[0] == "pun" else None
                        log.save(path)
                    prefixes = [len(views)] if spec == "all-eval" else [k for k in config.score_at if k <= len(views)]
                    clock = time.perf_counter()
                    scores = scorer.score(views, prefixes)
                    score_s = time.perf_counter() - clock
                except (RadianceFieldError, NerfstudioError) as error:  # this cell has no score; the others go on
                    print(f"{env.name} seed {seed} {spec}: failed ({error})", flush=True)
                    failures.append({"object": env.name, "method": spec, "seed": seed, "reason": str(error)})
                    continue
                for k, values in scores.items():
                    rows.append({"object": env.name, "method": spec, "seed": seed, "views": k, **values})
                timing[spec].append({**log.timings, **log.resources, "score_s": score_s,
                                     "fallbacks": log.fallbacks, "object": env.name, "seed": seed})  # fmt: skip
                if progress:
                    at = scores[max(scores)]
                    print(f"{env.name} seed {seed} {spec:>24}: {max(scores)} views  PSNR {at['psnr']:.2f}  "
                          f"Vis {at['vis']:.3f}  select {log.timings['total_s']:.2f}s  score {score_s:.2f}s "
                          f"[{time.perf_counter() - started:.0f}s]", flush=True)  # fmt: skip
    return write_reports(out, rows, timing, config, failures)


def mean_std_over_seeds(rows: list[dict[str, Any]], column: str) -> tuple[float, float]:
    by_seed = defaultdict(list)
    for row in rows:
        if column in row and np.isfinite(row[column]):
            by_seed[row["seed"]].append(row[column])
    means = [float(np.mean(values)) for values in by_seed.values()]
    if not means:
        return float("nan"), float("nan")
    return float(np.mean(means)), float(np.std(means))


def _win_tie_loss(pairs: list[tuple[dict, dict]], column: str) -> str:
    """``wins / ties / losses`` of the first row of each pair against the second, in ``column``'s direction."""
    sign = 1.0 if HIGHER_IS_BETTER[column] else -1.0
    differences = [sign * (a[column] - b[column]) for a, b in pairs]
    wins, ties = sum(d > 0 for d in differences), sum(d == 0 for d in differences)
    return f"{wins} / {ties} / {len(differences) - wins - ties}"


def paired_difference(pairs: list[tuple[dict, dict]], column: str, resamples: int = 10_000) -> str:
    """Mean of (first − second) over the pairs, and its 95 % bootstrap interval over objects.

    Objects are resampled with all their seeds (the seeds of one object are not independent), from a
    fixed generator, so the interval is the same on every run of the same scores.
    """
    differences = [(a["object"], a[column] - b[column]) for a, b in pairs]
    by_object: dict[str, list[float]] = defaultdict(list)
    for name, difference in differences:
        by_object[name].append(difference)
    per_object = np.array([np.mean(values) for values in by_object.values()])
    draws = np.random.default_rng(0).integers(0, len(per_object), (resamples, len(per_object)))
    low, high = np.percentile(per_object[draws].mean(axis=1), [2.5, 97.5])
    digits = 2 if column == "psnr" else 4
    mean = float(np.mean([difference for _, difference in differences]))
    return f"{mean:+.{digits}f} [{low:+.{digits}f}, {high:+.{digits}f}]"


def write_reports(out: Path, rows: list[dict[str, Any]], timing: dict[str, list[dict[str, float]]],
                  config: EvaluateConfig, failures: list[dict[str, str]] | None = None) -> dict[str, Any]:  # fmt: skip
    """Write scores.csv, table.{csv,md}, wins.md, timing.md, metric_vs_views.png and, when objects could
    not be opened, failures.json (table.md names them)."""
    failures = failures or []
    columns = [column for column in TABLE_COLUMNS if any(column in row for row in rows)]
    with open(out / "scores.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, ["object", "method", "seed", "views", *columns])
        writer.writeheader()
        writer.writerows({key: row.get(key) for key in writer.fieldnames} for row in rows)

    def final(method: str) -> list[dict[str, Any]]:
        chosen = [row for row in rows if row["method"] == method]
        return [row for row in chosen if row["views"] == max(r["views"] for r in chosen)] if chosen else []

    table = {}
    for method in config.methods:
        picked = final(method)
        table[method] = {"views": picked[0]["views"] if picked else 0,
                         **{column: mean_std_over_seeds(picked, column) for column in columns}}  # fmt: skip
    objects = len({row["object"] for row in rows})
    arrow = {column: "↑" if HIGHER_IS_BETTER[column] else "↓" for column in columns}
    header = ["method", "views", *[f"{column} {arrow[column]}" for column in columns]]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    with open(out / "table.csv", "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["method", "views", *[f"{c}_{s}" for c in columns for s in ("mean", "std")]])
        for method, entry in table.items():
            writer.writerow([method, entry["views"], *[f"{v:.6g}" for c in columns for v in entry[c]]])
            cells = [f"{entry[c][0]:.4g} ± {entry[c][1]:.2g}" for c in columns]
            lines.append(f"| {method} | {entry['views']} | " + " | ".join(cells) + " |")
    note = (f"\n{objects} objects × {len(config.seeds)} seeds; mean ± std over seeds of the per-seed mean "
            f"over objects; reconstruction: {_BACKBONE_NOTES[config.backbone]}.\n")  # fmt: skip
    counts = {method: len({row["object"] for row in rows if row["method"] == method}) for method in config.methods}
    fewer = {method: count for method, count in counts.items() if 0 < count < objects}
    if fewer:
        note += ("\nOn fewer objects (max_objects_per_method): "
                 + ", ".join(f"{method} on {count}" for method, count in fewer.items())
                 + "; their rows, and their differences in wins.md, are over those objects only.\n")  # fmt: skip
    note += "".join(f"\n- {column}: {COLUMN_NOTES[column]}" for column in columns if column in COLUMN_NOTES) + "\n"
    weights = {"lpips": "lpips_weights", "lpips_alex": "lpips_alex_weights"}
    missing = [name for name in weights if name not in columns]
    if missing:
        note += f"\n{', '.join(missing)} left out: no local weights ({', '.join(weights[n] for n in missing)}).\n"
    if failures:
        names = ", ".join(failure["object"] + (f" ({failure['method']}, seed {failure['seed']})"
                                               if "method" in failure else "") for failure in failures)  # fmt: skip
        note += f"\n**{len(failures)} objects or cells failed and are not in the table**: {names} (failures.json).\n"
        (out / "failures.json").write_text(json.dumps(failures, indent=2))
    (out / "table.md").write_text("\n".join(lines) + "\n" + note)

    compared = ("psnr", "vis")
    header = " | ".join([*(f"{c} win / tie / loss" for c in compared), *(f"{c} Δ [95 % CI]" for c in compared)])
    wins = [f"| method | vs | {header} |", "|---|---|---|---|---|---|"]
    for reference in ("random", "uniform", "all-eval"):  # all-eval: the upper bound, same backbone on the 40 views
        base = {(r["object"], r["seed"]): r for r in final(reference)}
        for method in config.methods:
            if method in (reference, "all-eval") or not base:
                continue
            pairs = [(row, base[(row["object"], row["seed"])]) for row in final(method)
                     if (row["object"], row["seed"]) in base]  # fmt: skip
            if pairs:
                cells = [_win_tie_loss(pairs, c) for c in compared] + [paired_difference(pairs, c) for c in compared]
                wins.append(f"| {method} | {reference} | " + " | ".join(cells) + " |")
    wins.append(
        "\nPer object and seed (same candidates and first view); a tie is an equal score (Vis saturates "
        "on simple objects). Δ: the method minus the reference, mean over objects and seeds, with a 95 % "
        "bootstrap interval that resamples objects (an interval containing 0: no difference shown)."
    )
    (out / "wins.md").write_text("\n".join(wins) + "\n")

    timing_lines = ["| method | select s | render s | inference s | retrain s | total s | score s | peak RAM MB"
                    " | peak GPU MB | fallbacks |", "|" + "---|" * 10]  # fmt: skip
    for method, entries in timing.items():

        def mean(key: str, entries=entries) -> float:
            return float(np.mean([entry.get(key, np.nan) for entry in entries]))

        timing_lines.append(
            f"| {method} | {mean('select_s'):.3f} | {mean('render_s'):.3f} | {mean('inference_s'):.3f} | "
            f"{mean('retrain_s'):.3f} | {mean('total_s'):.3f} | {mean('score_s'):.3f} | "
            f"{max(entry.get('peak_rss_mb', 0) for entry in entries):.0f} | "
            f"{mean('peak_gpu_mb') if any('peak_gpu_mb' in entry for entry in entries) else float('nan'):.0f} | "
            f"{sum(entry.get('fallbacks', 0) for entry in entries)} |"
        )
    ratios = _speed_ratios(timing)
    (out / "timing.md").write_text(
        "\n".join(timing_lines) + "\n\nSeconds per selection of one object "
        "(mean); peak RAM is the process's peak so far (methods run in one process). total s is the whole "
        "selection: candidates, rendering, inference and retraining.\n" + ratios
    )
    plot_metric_vs_views(rows, config.methods, out / "metric_vs_views.png")
    summary = {"table": table, "objects": objects, "objects_per_method": counts, "seeds": list(config.seeds),
               "failures": failures}  # fmt: skip
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    return {"table": table, "rows": rows, "timing": dict(timing), "failures": failures, "objects": objects,
            "objects_per_method": counts}  # fmt: skip


#: The paper's PSNR at 20 views (its Tab. 1, instant-NGP trained on the chosen views; PROTOCOL §5), by
#: suite and this project's method name, for protocol.md. The paper gives no WD row in that table.
PAPER_PSNR = {
    "num-inst": {"pun": 33.19, "activenerf": 32.71, "nvf": 33.08, "uniform": 31.14, "all-eval": 36.47},
    "num-cat": {"pun": 34.74, "activenerf": 33.16, "nvf": 33.15, "uniform": 31.62, "all-eval": 36.91},
}


def write_protocol(out: Path, results: dict[str, dict[str, Any]], config: EvaluateConfig) -> Path:
    """``protocol.md``: for each suite, the table at ``num_views`` with each method's object count and the
    paper's PSNR beside it, the paired differences (the suite's wins.md) and the speed ratios (timing.md)."""
    lines = [f"# The protocol: {', '.join(results)}", "",
             f"Reconstruction: {_BACKBONE_NOTES[config.backbone]}. Seeds {list(config.seeds)}; "
             f"{config.num_views} views chosen from {config.num_candidates} candidates a step. Each suite's "
             "files (scores.csv, table.md, wins.md, timing.md, metric_vs_views.png, logs/) are in its folder.",
             ""]  # fmt: skip
    for name, result in results.items():
        folder = out / name
        paper = PAPER_PSNR.get(name, {})
        columns = [c for c in TABLE_COLUMNS if any(c in entry for entry in result["table"].values())]
        header = ["method", "views", "objects", *[f"{c} {'↑' if HIGHER_IS_BETTER[c] else '↓'}" for c in columns]]
        header.insert(4, "paper psnr")
        lines += [f"## {name}: {result['objects']} objects", "", "| " + " | ".join(header) + " |",
                  "|" + "---|" * len(header)]  # fmt: skip
        for method, entry in result["table"].items():
            cells = [f"{entry[c][0]:.4g} ± {entry[c][1]:.2g}" for c in columns]
            cells.insert(1, f"{paper[method]:.2f}" if method in paper else "–")
            count = result["objects_per_method"].get(method, 0)
            lines.append(f"| {method} | {entry['views']} | {count} | " + " | ".join(cells) + " |")
        lines += ["", "± is the std over seeds of the per-seed mean over objects (0 with one seed); the paper's "
                  "column is its 20-view PSNR (instant-NGP, ShapeNet objects at 512 px).", ""]  # fmt: skip
        wins = (folder / "wins.md").read_text().strip() if (folder / "wins.md").is_file() else ""
        speed = (folder / "timing.md").read_text().split("Speed (", 1)
        lines += ["Paired differences (wins.md):", "", wins, ""]
        if len(speed) == 2:
            lines += ["Speed (" + speed[1].strip(), ""]
        if result["failures"]:
            lines += [f"**{len(result['failures'])} objects or cells failed** (`{name}/failures.json`).", ""]
    path = out / "protocol.md"
    path.write_text("\n".join(lines))
    return path


_BACKBONE_NOTES = {
    "fused-points": "fused points (the chosen views' RGB-D splatted; pun_lightning.avs.scoring)",
    "radiance-field": "a radiance field trained from scratch on the chosen views' colour and alpha "
    "(pun_lightning.avs.radiance_field)",
    "nerfstudio": "an external nerfstudio trained on the chosen views and scored by its ns-eval "
    "(pun_lightning.avs.nerfstudio; no MSE or mesh metrics)",
}


def _speed_ratios(timing: dict[str, list[dict[str, float]]]) -> str:
    """How many times faster each PUN variant selects than each retraining baseline (the ratio of mean
    ``total_s``) on the objects and seeds both ran, for timing.md: a baseline capped to fewer objects
    (``max_objects_per_method``) is compared on those objects only."""
    lines = []
    for baseline in ("wd", "activenerf"):
        if baseline not in timing:
            continue
        slow_by = {(entry.get("object"), entry.get("seed")): entry["total_s"] for entry in timing[baseline]}
        for method, entries in timing.items():
            if parse_method(method)[0] != "pun":
                continue
            pairs = [(entry["total_s"], slow_by[key]) for entry in entries
                     if (key := (entry.get("object"), entry.get("seed"))) in slow_by]  # fmt: skip
            if not pairs:
                continue
            fast, slow = (float(np.mean(values)) for values in zip(*pairs, strict=True))
            lines.append(f"- {method} is {slow / fast:.0f}× faster than {baseline} ({fast:.2f} s against "
                         f"{slow:.1f} s a selection, on the {len(pairs)} object-seed pairs both ran)")  # fmt: skip
    return (
        "\nSpeed (the paper reports about 400× against its NeRF baselines):\n\n" + "\n".join(lines) + "\n"
        if lines
        else ""
    )


def plot_metric_vs_views(rows: list[dict[str, Any]], methods: list[str], path: Path,
                         metrics: tuple[str, ...] = ("psnr", "vis")) -> Path:  # fmt: skip
    """Mean metric against the number of views, one line per method (``all-eval`` as a dashed level)."""
    figure = new_figure(figsize=(5 * len(metrics), 3.6))
    axes = figure.subplots(1, len(metrics))
    for axis, metric in zip(np.atleast_1d(axes), metrics, strict=True):
        for method in methods:
            chosen = [row for row in rows if row["method"] == method and metric in row]
            if not chosen:
                continue
            ks = sorted({row["views"] for row in chosen})
            means = [np.mean([row[metric] for row in chosen if row["views"] == k]) for k in ks]
            if method == "all-eval":
                axis.axhline(means[-1], linestyle="--", color="grey", label=f"all-eval ({ks[-1]} views)")
            else:
                axis.plot(ks, means, marker="o", markersize=3, label=method)
        axis.set_xlabel("number of views")
        axis.set_ylabel(metric)
        axis.grid(alpha=0.3)
    np.atleast_1d(axes)[0].legend(fontsize=7)
    figure.tight_layout()
    return save_figure(figure, path, dpi=120)


__all__ = [
    "DEFAULT_METHODS",
    "METHODS",
    "PAPER_PSNR",
    "SUITE_KEYS",
    "EvaluateConfig",
    "evaluate",
    "resolve_checkpoint",
    "write_protocol",
    "write_reports",
]
