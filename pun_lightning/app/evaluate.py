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
import functools
import json
import time
from collections import defaultdict
from pathlib import Path
from typing import Any, ClassVar

from data_gen.bank import bank_config_from_yaml, make_banks
from data_gen.objects.sources import ObjectLoadError
from data_gen.settings import RenderSettings
from pun_lightning.app.environments import BlenderEnvironment
from pun_lightning.app.reports import write_protocol, write_reports
from pun_lightning.app.sources import mesh_object_scale, selection_parts, training_objects
from pun_lightning.avs.backbones import backbone_names, get_backbone, make_backbone
from pun_lightning.avs.environment import BankEnvironment
from pun_lightning.avs.methods import get_method, method_names, parse_method
from pun_lightning.avs.nerfstudio import NerfstudioConfig, NerfstudioError
from pun_lightning.avs.policy import PolicyConfig
from pun_lightning.avs.radiance_field import FIELD_REVISION, RadianceFieldConfig, RadianceFieldError
from pun_lightning.avs.rollout import NUM_CANDIDATES, NUM_VIEWS, SelectionLog, log_name, select_and_score
from pun_lightning.avs.scoring import Scorer
from pun_lightning.formats.banks import BankError, across_categories, find_banks, find_incomplete_banks
from pun_lightning.formats.records import read_record, write_json_atomic
from pun_lightning.formats.shards import file_sha256
from pun_lightning.geometry.samplers import SamplerName
from pun_lightning.metrics import ImageMetrics
from pun_lightning.settings import from_mapping

#: The methods evaluate runs when a config names none: the registry's ``default`` ones.
DEFAULT_METHODS = method_names(default=True)


@dataclasses.dataclass(frozen=True)
class SelectionSettings:
    """What a selection takes, the same keys for ``select`` and ``evaluate`` (both configs derive from it).

    Attributes:
        ckpt: the UPNet checkpoint of the methods that need a model; a glob
            (``runs/quickstart/**/last.ckpt``) takes the newest match.
        render: Blender settings for mesh files (over those of the model's training data).
        num_views: views per selection.
        num_candidates: candidates per step.
        object_scale: bounding-box diagonal of a mesh file in the world; null: the model's dataset's
            ``objects.scale``, else 2 (``mesh_object_scale``). A view bank has its own.
        sampler: candidate directions, ``area_uniform`` or the reference's ``polar_uniform``.
        backbone: the reconstruction scored at the evaluation views: ``fused-points`` (the chosen
            views' RGB-D fused and splatted; fast, saturates with many views) or ``radiance-field``
            (a voxel field trained from scratch on the chosen views' colour and alpha,
            ``pun_lightning.avs.radiance_field``) or ``nerfstudio`` (``ns-train`` and ``ns-eval`` of an
            external nerfstudio, the paper's instant-NGP); docs/avs.md compares them.
        radiance_field: the radiance field (``RadianceFieldConfig``) of ``backbone: radiance-field`` and
            of the retraining baselines ``wd`` and ``activenerf``; its box follows each object's scale
            unless ``radiance_field.object_scale`` is set.
        fuse_cpu: run UPNet through oneDNN-fused TorchScript (``ModelUMaps``; about 20 % faster on a CPU).
    """

    ckpt: str | None = None
    render: dict[str, Any] = dataclasses.field(default_factory=dict)
    num_views: int = NUM_VIEWS
    num_candidates: int = NUM_CANDIDATES
    object_scale: float | None = None
    sampler: SamplerName = "area_uniform"
    backbone: str = "fused-points"
    radiance_field: RadianceFieldConfig = dataclasses.field(default_factory=RadianceFieldConfig)
    fuse_cpu: bool = False

    def __post_init__(self) -> None:
        # nested settings given as mappings (a YAML file, a sweep, Python) become their dataclasses here
        object.__setattr__(self, "radiance_field", from_mapping(RadianceFieldConfig, self.radiance_field,
                                                                "radiance_field"))  # fmt: skip
        if self.backbone not in backbone_names():
            raise ValueError(f"backbone {self.backbone!r} is not one of {list(backbone_names())}")


@dataclasses.dataclass(frozen=True)
class EvaluateConfig(SelectionSettings):
    """An evaluation run; every field is a config key (those of ``SelectionSettings`` too).

    Attributes:
        out_dir: where logs, scores, tables and the figure go.
        banks: a folder of view banks (or one bank); mutually exclusive with ``objects``.
        bank_config: a ``python -m data_gen bank`` config run first when ``banks`` has no banks yet.
        objects: mesh files rendered on demand with Blender (``render`` settings).
        methods: method names (``pun_lightning.avs.methods``), PUN variants as ``pun:small+all@0.1``.
        seeds: selection seeds (candidates and first view).
        score_at: numbers of views at which to score.
        max_objects: use at most this many objects, one category at a time (``across_categories``:
            three held-out objects are a car, a chair and a car), whatever else the bank folder holds.
        policy: PUN policy settings every ``pun`` method starts from: the ``PolicyConfig`` fields that
            differ from its defaults (a mapping, checked against ``PolicyConfig`` when the config is
            read; its ``metric`` is the UMaps' own unless set here).
        oracle_nside: anchors of the oracle's UMaps (default: the model's).
        cr_threshold: completion-ratio distance.
        surface_samples: true-surface points for the mesh metrics.
        coverage_px: rays per image side for Vis and Vis. A. (``Scorer``; null: the views' resolution).
        lpips_weights: local LPIPS-VGG weights (adds the ``lpips`` column).
        lpips_alex_weights: local LPIPS-AlexNet weights (adds ``lpips_alex``, the reference's evaluation LPIPS).
        nerfstudio: the ``NerfstudioConfig`` of ``backbone: nerfstudio`` (an external nerfstudio
            found through ``ns_train`` / ``ns_eval``; ``pun_lightning.avs.nerfstudio``).
        logs: a folder of selection logs to score instead of selecting.
        max_objects_per_method: run a method on only its first N objects (``{wd: 1}``: the retraining
            baselines cost minutes an object on a CPU); the table names each method's object count. This
            key and the two other ``_per_method`` ones may name methods not in ``methods`` (unused there:
            ``--methods`` runs a few of a config's methods with its keys); a name that is no method fails.
        suites: named object sets, each evaluated in turn into ``out_dir/<name>``, with its own
            ``SUITE_KEYS`` (``banks``, ``bank_config``, ``objects``, ``max_objects``) over the top-level
            ones; ``protocol.md`` gathers them (``{num-inst: {banks: ..., bank_config: ...}, num-cat: ...}``).
        seeds_per_method: a method's own seeds instead of ``seeds`` (``{tammes-ref: [0]}`` for a method that
            draws nothing; ``{uniform-rotation: [0, 1, 2, 3, 4, 5, 6, 7]}``: 8 rotations).
        score_at_per_method: a method's own numbers of views to score at instead of ``score_at``.
        resume: keep the cells (object × method × seed) already scored in ``out_dir/cells/`` with the same
            settings, so a killed run goes on where it stopped; a cell scored with other settings stops
            the run, naming the keys that differ (another ``out_dir``, or remove the folder). Every run
            writes its cells, whether or not it resumes.
        scored_only: with ``resume``, score nothing: the reports (and ``protocol.md``) are written from
            the cells already scored, and the cells not scored yet are counted in them (``pending`` in
            ``summary.json``), so a run that takes several sittings reports what finished.
    """

    out_dir: str = "runs/avs"
    banks: str | None = None
    bank_config: str | None = None
    objects: list[str] | None = None
    methods: list[str] = dataclasses.field(default_factory=lambda: list(DEFAULT_METHODS))
    seeds: list[int] = dataclasses.field(default_factory=lambda: [0, 1, 2])
    score_at: list[int] = dataclasses.field(default_factory=lambda: [1, 2, 3, 5, 10, 15, 20])
    max_objects: int | None = None
    policy: dict[str, Any] = dataclasses.field(default_factory=dict)
    oracle_nside: int | None = None
    cr_threshold: float = 0.01
    surface_samples: int = 10_000
    coverage_px: int | None = 512
    lpips_weights: str | None = None
    lpips_alex_weights: str | None = None
    nerfstudio: NerfstudioConfig = dataclasses.field(default_factory=NerfstudioConfig)
    logs: str | None = None
    max_objects_per_method: dict[str, int] = dataclasses.field(default_factory=dict)
    suites: dict[str, dict[str, Any]] | None = None
    seeds_per_method: dict[str, list[int]] = dataclasses.field(default_factory=dict)
    score_at_per_method: dict[str, list[int]] = dataclasses.field(default_factory=dict)
    resume: bool = False
    scored_only: bool = False

    #: Fields held as mappings of a settings class's fields (what differs from its defaults).
    MAPPINGS: ClassVar[dict[str, type]] = {"policy": PolicyConfig}

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "nerfstudio", from_mapping(NerfstudioConfig, self.nerfstudio, "nerfstudio"))
        from_mapping(PolicyConfig, self.policy, "policy")  # unknown keys and bad values fail here
        for spec in self.methods:
            parse_method(spec)
        if self.scored_only and not self.resume:
            raise ValueError("scored_only: true reports the cells that resume keeps; set resume: true too")
        # A per-method key may name any method: one not in ``methods`` is unused, so a run of a few of a
        # config's methods (``--methods``) keeps its keys; a name that is no method is refused.
        for key in ("max_objects_per_method", "seeds_per_method", "score_at_per_method"):
            for spec in getattr(self, key):
                try:
                    parse_method(spec)
                except ValueError as error:
                    raise ValueError(f"{key}: {error}") from None
        for spec, count in self.max_objects_per_method.items():
            if not isinstance(count, int) or count < 1:
                raise ValueError(f"max_objects_per_method: {spec}: {count!r} is not a positive object count")
        for key in ("seeds_per_method", "score_at_per_method"):
            for spec, values in getattr(self, key).items():
                if not (isinstance(values, list) and values and all(isinstance(v, int) and v >= 0 for v in values)):
                    raise ValueError(f"{key}: {spec}: {values!r} is not a list of non-negative integers")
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
        needs_model = [spec for spec in self.methods if get_method(spec).needs == "model"]
        if needs_model and self.ckpt is None and self.logs is None:
            raise ValueError(f"evaluate: methods {needs_model} need a UPNet checkpoint but ckpt is not set")
        entry = get_backbone(self.backbone)
        if entry.external:  # its commands must exist before anything runs
            make_backbone(self.backbone, getattr(self, entry.key))
        if self.coverage_px is not None and self.coverage_px < 1:
            raise ValueError(f"evaluate: coverage_px must be a positive pixel count or null, got {self.coverage_px}")

    def method_seeds(self, spec: str) -> list[int]:
        return self.seeds_per_method.get(spec, self.seeds)

    def all_seeds(self) -> list[int]:
        """Every seed some method runs, in order of first appearance."""
        return list(dict.fromkeys([*self.seeds, *(s for seeds in self.seeds_per_method.values() for s in seeds)]))

    def cell_settings(self, spec: str, checkpoint_sha256: str | None = None) -> dict[str, Any]:
        """What a cell's scores depend on besides its object, method and seed (``resume`` compares them):
        the checkpoint's content (its SHA-256, for a method that reads the model: the same weights at
        another path resume, other weights at the same path do not), the settings of selection and of
        scoring, and the method's numbers of views."""
        keys = (
            "render",
            "num_views",
            "num_candidates",
            "object_scale",
            "sampler",
            "backbone",
            "policy",
            "oracle_nside",
            "cr_threshold",
            "surface_samples",
            "coverage_px",
            "lpips_weights",
            "lpips_alex_weights",
        )
        # and every backbone's settings (its registry entry names the key; None where this config has none)
        keys += tuple(dict.fromkeys(get_backbone(name).key for name in backbone_names()))
        settings = {key: getattr(self, key, None) for key in keys}
        settings = json.loads(json.dumps(settings, default=lambda value: dataclasses.asdict(value)))
        model = get_method(spec).needs == "model"
        return {
            **settings,
            # the field's code changes numbers at the same settings: a cell of an earlier revision is another scorer's
            "radiance_field_revision": FIELD_REVISION,
            "checkpoint_sha256": checkpoint_sha256 if model else None,
            "score_at": self.score_at_per_method.get(spec, self.score_at),
        }

    def suite(self, name: str) -> EvaluateConfig:
        """The config of one suite: its keys over the top-level ones, output in ``out_dir/<name>``."""
        keys = self.suites[name]
        objects = {"banks": None, "bank_config": None, "objects": None} if {"banks", "objects"} & set(keys) else {}
        return dataclasses.replace(self, suites=None, out_dir=str(Path(self.out_dir) / name), **{**objects, **keys})


#: What a suite may set; everything else is shared by all suites of a run.
SUITE_KEYS = ("banks", "bank_config", "objects", "max_objects")


#: The folder of ``out_dir`` that holds one record per scored cell (``resume``).
CELLS = "cells"


@functools.cache
def host() -> dict[str, Any]:
    """Where a cell was scored: torch's version, the CPU's vector instructions that its kernels use, the
    threads and the CPU's model. Not a setting (resume does not compare it): a fit is the same to the bit
    on one machine, build and thread count, but another CPU (AVX2 against AVX-512) sums in another
    order, and a 20-view score can move by a few hundredths of a dB (docs/avs.md, "The same field")."""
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


def _environments(config: EvaluateConfig, failures: list[dict[str, str]], object_scale: float,
                  progress: bool = True):  # fmt: skip
    """The objects' environments (mesh files scaled to ``object_scale``); one that cannot be opened (a
    broken bank or mesh) is appended to ``failures`` with the reason, and the run goes on with the next."""
    if config.banks is not None:
        root = Path(config.banks)
        prepare_banks(config, failures, progress)
        if config.bank_config is None:  # with one, the bank run has named them already
            for path, reason in find_incomplete_banks(root).items():  # they were left out silently, exit 0
                print(f"{path}: skipped ({reason})", flush=True)
                failures.append({"object": str(path), "reason": reason})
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
                                         object_scale=object_scale)  # fmt: skip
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
    environments = _environments(config, failures, mesh_object_scale(parts.data_hparams, config.object_scale),
                                 progress)  # fmt: skip
    for position, env in enumerate(environments):
        if trained_on is not None and env.name in trained_on[0]:
            raise ValueError(
                f"{env.name} is a training object of {parts.checkpoint} (the train split of {trained_on[1]}): "
                "a score on it measures memory, not selection; evaluate on val, test or held-out objects "
                "(the bank config's split)"
            )
        env_parts = parts.at_scale(env.object_scale)  # the object's scale sizes the retrained field's box
        scorer = None  # made for the first cell scored here (none with scored_only)
        for seed in config.all_seeds():
            for spec in config.methods:
                if position >= config.max_objects_per_method.get(spec, position + 1):
                    continue
                if seed not in config.method_seeds(spec):
                    continue
                path = out / "logs" / log_name(env.name, spec, seed)
                cell = out / CELLS / path.name
                settings = config.cell_settings(spec, checkpoint_sha256)
                record = read_cell(cell, settings) if config.resume else None
                if record is None and config.scored_only:
                    pending.append({"object": env.name, "method": spec, "seed": seed})
                    continue
                if record is None:
                    if scorer is None:
                        scorer = scorer_for(config, env, image_metrics)
                    try:
                        logged = SelectionLog.load(Path(config.logs) / path.name) if config.logs is not None else None
                        run = select_and_score(
                            env,
                            scorer,
                            spec,
                            env_parts,
                            config.num_views,
                            seed,
                            config.num_candidates,
                            settings["score_at"],
                            log=logged,
                        )
                        if logged is None:
                            run.log.save(path)
                    except (RadianceFieldError, NerfstudioError) as error:  # this cell has no score; the others go on
                        print(f"{env.name} seed {seed} {spec}: failed ({error})", flush=True)
                        failures.append({"object": env.name, "method": spec, "seed": seed, "reason": str(error)})
                        continue
                    log = run.log
                    record = {
                        "method": spec,
                        "settings": settings,
                        "host": host(),
                        "scores": {str(k): v for k, v in run.scores.items()},
                        "timing": {
                            **log.timings,
                            **log.resources,
                            "score_s": run.score_s,
                            "fallbacks": log.fallbacks,
                            "object": env.name,
                            "seed": seed,
                        },
                    }
                    write_json_atomic(cell, record, indent=1)
                scores = {int(k): values for k, values in record["scores"].items()}
                for k, values in scores.items():
                    rows.append({"object": env.name, "method": spec, "seed": seed, "views": k, **values})
                timing[spec].append(record["timing"])
                if progress:
                    at = scores[max(scores)]
                    print(
                        f"{env.name} seed {seed} {spec:>24}: {max(scores)} views  PSNR {at['psnr']:.2f}  "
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


__all__ = [
    "DEFAULT_METHODS",
    "SUITE_KEYS",
    "EvaluateConfig",
    "evaluate",
    "prepare_banks",
    "scorer_for",
]
