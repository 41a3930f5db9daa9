"""The evaluate config: the settings of selection and scoring (``SelectionSettings``) and of a run
(``EvaluateConfig``: objects, methods, seeds, suites, resume), checked when it is made."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any, ClassVar, Literal

from pun_lightning.app.sweep.executors import executor_problem
from pun_lightning.avs.backbones import backbone_names, get_backbone, make_backbone
from pun_lightning.avs.methods import get_method, method_names, parse_method
from pun_lightning.avs.nerfstudio import NerfstudioConfig
from pun_lightning.avs.policy import PolicyConfig
from pun_lightning.avs.radiance_field import FIELD_REVISION, RadianceFieldConfig, recorded
from pun_lightning.avs.rollout import NUM_CANDIDATES, NUM_VIEWS
from pun_lightning.geometry.samplers import SamplerName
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
            external nerfstudio, the paper's instant-NGP); studies/backbones/README.md compares them.
        radiance_field: the radiance field (``RadianceFieldConfig``) of ``backbone: radiance-field`` and
            of the retraining baselines ``wd`` and ``activenerf``; its box follows each object's scale
            unless ``radiance_field.object_scale`` is set.
        fuse_cpu: run UPNet through oneDNN-fused TorchScript (``ModelUMaps``; about 20 % faster on a CPU).
        distinct_views: no method chooses a view it already holds: a step's candidates that would
            observe one are dropped before the method sees them (``rollout.unheld``). False is the
            earlier rule, under which a bank's view could be chosen again (``pun-oracle`` held 17.8
            distinct views of 20 on average); the first verdict's cells were scored so
            (configs/avs/quickstart_verdict.yaml sets it).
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
    distinct_views: bool = True

    def __post_init__(self) -> None:
        # nested settings given as mappings (a YAML file, a sweep, Python) become their dataclasses here
        object.__setattr__(self, "radiance_field", from_mapping(RadianceFieldConfig, self.radiance_field,
                                                                "radiance_field"))  # fmt: skip
        if self.backbone not in backbone_names():
            raise ValueError(f"backbone {self.backbone!r} is not one of {list(backbone_names())}")
        from data_gen.settings import RenderSettings  # no bpy: the settings' dataclass only

        from_mapping(RenderSettings, self.render, "render")  # a typo is refused, whether or not a mesh is rendered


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
        executor: where the cells run, one task each, as the sweeps' do
            (``pun_lightning.app.sweep.executors``): ``{name: local}`` in this process (the default),
            ``{name: local, workers: N}`` on N worker processes of this machine, ``{name: slurm,
            parameters: {...}}`` as a Slurm job array through submitit (``cluster: debug`` runs it in
            this process); ``threads``: torch threads per process that scores (a fit is the same to the
            bit at the same thread count).
        candidates: where a bank's candidates come from. ``bank`` (the default): its own dense views, the
            same directions at every step (a direction between them snaps to the nearest). ``rendered``:
            fresh directions from ``sampler`` at every step, and each chosen view rendered on demand at
            exactly its pose with the bank's settings (``RenderedBankEnvironment``; Blender in every
            process that scores); the ground truth stays the bank's.
        holdout_views: also score every cell at the held-out evaluation grid of this many views
            (``psnr_holdout``, ``psnr_holdout_masked``; the bank's ``holdout.npz``, which the bank config's
            ``holdout_views`` renders; a mesh file renders it), and with the masked PSNR
            (``psnr_masked``; ``pun_lightning.avs.scoring``). null: the 40 reference poses only.
        claim_timeout_min: a cell being scored is claimed (``cells/<name>.claim``), so no other task or
            run starts it; a claim of a process gone from this machine is taken over at once, one of
            another machine after this many minutes (null: never).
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
    executor: dict[str, Any] = dataclasses.field(default_factory=lambda: {"name": "local"})
    claim_timeout_min: float | None = 720.0
    holdout_views: int | None = None
    candidates: Literal["bank", "rendered"] = "bank"

    #: Fields held as mappings of a settings class's fields (what differs from its defaults).
    MAPPINGS: ClassVar[dict[str, type]] = {"policy": PolicyConfig}

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "nerfstudio", from_mapping(NerfstudioConfig, self.nerfstudio, "nerfstudio"))
        from_mapping(PolicyConfig, self.policy, "policy")  # unknown keys and bad values fail here
        for spec in self.methods:
            parse_method(spec)
        problem = executor_problem(self.executor)
        if problem is not None:
            raise ValueError(f"evaluate: {problem}")
        for problem in self._value_problems():
            raise ValueError(f"evaluate: {problem}")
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

    def _value_problems(self) -> list[str]:
        """The values that were accepted in silence and gave wrong tables (docs/reliability.md)."""
        problems = []
        if not (isinstance(self.cr_threshold, (int, float)) and math.isfinite(self.cr_threshold)
                and self.cr_threshold > 0):  # fmt: skip
            problems.append(f"cr_threshold must be a positive distance, got {self.cr_threshold!r}")
        if self.max_objects is not None and not (isinstance(self.max_objects, int) and self.max_objects >= 1):
            problems.append(f"max_objects must be a positive object count or null, got {self.max_objects!r}")
        if self.object_scale is not None and not (math.isfinite(self.object_scale) and self.object_scale > 0):
            problems.append(f"object_scale must be a positive length or null, got {self.object_scale!r}")
        for key in ("lpips_weights", "lpips_alex_weights"):  # before out_dir is made (it was left empty)
            value = getattr(self, key)
            if value is not None and not Path(value).is_file():
                problems.append(f"{key}: {value} is not a file (local LPIPS weights; null leaves the column out)")
        if self.candidates not in ("bank", "rendered"):
            problems.append(f"candidates must be 'bank' or 'rendered', got {self.candidates!r}")
        elif self.candidates == "rendered" and self.banks is None and self.suites is None:
            problems.append("candidates: rendered renders a bank's object on demand; it needs banks (mesh files "
                            "given as objects are rendered on demand already)")  # fmt: skip
        if self.holdout_views is not None and not (isinstance(self.holdout_views, int) and self.holdout_views >= 1):
            problems.append(f"holdout_views must be a positive number of views or null, got {self.holdout_views!r}")
        bad = [k for k in self.score_at if not isinstance(k, int) or k < 1]
        if bad:  # (one past num_views is left out of the tables: a sweep over num_views keeps one score_at)
            problems.append(f"score_at: {bad} are not numbers of views")
        elif isinstance(self.num_views, int) and self.score_at and min(self.score_at) > self.num_views:
            problems.append(f"score_at: none of {self.score_at} is at most num_views {self.num_views}: nothing "
                            "would be scored")  # fmt: skip
        return problems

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
        settings["radiance_field"] = recorded(settings["radiance_field"])
        model = get_method(spec).needs == "model"
        return {
            **settings,
            # the field's code changes numbers at the same settings: a cell of an earlier revision is another scorer's
            "radiance_field_revision": FIELD_REVISION,
            "checkpoint_sha256": checkpoint_sha256 if model else None,
            "score_at": self.score_at_per_method.get(spec, self.score_at),
            # recorded only when on: the cells scored before the rule (which lack the key) are its "off"
            **({"distinct_views": True} if self.distinct_views else {}),
            # recorded only when set: the cells scored before the second grid lack it
            **({"holdout_views": self.holdout_views} if self.holdout_views is not None else {}),
            **({"candidates": self.candidates} if self.candidates != "bank" else {}),
        }

    def suite(self, name: str) -> EvaluateConfig:
        """The config of one suite: its keys over the top-level ones, output in ``out_dir/<name>``."""
        keys = self.suites[name]
        objects = {"banks": None, "bank_config": None, "objects": None} if {"banks", "objects"} & set(keys) else {}
        return dataclasses.replace(self, suites=None, out_dir=str(Path(self.out_dir) / name), **{**objects, **keys})


#: What a suite may set; everything else is shared by all suites of a run.
SUITE_KEYS = ("banks", "bank_config", "objects", "max_objects")
