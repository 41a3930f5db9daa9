"""A sweep's config, its grid of cells, and the names (hashes) of their datasets, models and results.

A sweep crosses the values of ``grid`` (and of each ``zip`` group, whose lists change together) into
cells. Each cell is a mapping of dotted keys to values over the base configs, routed by the first
part of the key:

- ``generate.<key>``: the data_gen config that the fit config's ``data.generate_config`` names
  (``generate.objects.instances_per_category``);
- ``fit.<key>``: the fit config (``fit.data.metric``, ``fit.model.num_anchors``, ``fit.seed_everything``);
- ``evaluate.<key>``: the evaluate config (``evaluate.policy.threshold``, ``evaluate.methods``).

Names are content hashes (``stable_hash``), so a cell, a dataset or a model is the same folder for
every sweep that needs the same thing, and editing a base config makes new names instead of
reusing results made with the old text:

- a dataset: the resolved data_gen config (the file with its overrides, without ``out_dir``);
- a model: the fit config's text (with the files it includes), its overrides and the dataset's name;
- a cell: the evaluate config's text, its overrides and the model's name.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import itertools
import json
from pathlib import Path
from typing import Any

import yaml

from pun_lightning.app.sweep.executors import executor_problem
from pun_lightning.settings import (
    ConfigFileError,
    SettingsError,
    check_key_path,
    check_keys,
    read_yaml,
    unknown_keys,
)

#: The config a key's first part routes it to.
STAGES = ("generate", "fit", "evaluate")
#: Keys that name a repetition, not a variant: the table averages over them.
DEFAULT_SEED_KEYS = ("fit.seed_everything",)


class SweepError(ValueError):
    """A sweep config that cannot run; the message names the key and value."""


@dataclasses.dataclass(frozen=True)
class SweepConfig:
    """A sweep: base configs, the grid over their keys, where it runs, and how its table is read.

    Attributes:
        name: the sweep's name (its W&B group, the table's title).
        out_dir: the sweep's folder: ``data/<hash>`` datasets, ``models/<hash>`` fits, ``cells/<hash>``
            evaluations, ``table.{md,csv,png}``.
        fit: a fit config (``configs/quickstart.yaml``); None: every cell evaluates ``evaluate``'s own
            checkpoint. With ``data.generate_config`` set in it, each cell's dataset is generated into
            ``out_dir/data/<hash>``.
        evaluate: an evaluate config (``configs/avs/*.yaml``); None: cells only train (and ``test``).
        grid: dotted key → list of values; the lists are crossed.
        fixed: dotted keys set in every cell (``{evaluate.methods: [pun], evaluate.score_at: [20]}``):
            part of each cell's name, not of its table label.
        zip: groups of keys that change together (``{fit.data.nside: [1, 2], fit.model.num_anchors:
            [12, 48]}``); the values of one group are zipped, the groups crossed with ``grid``.
        reference: the variant the table compares every row with (a mapping of its grid keys, and
            ``method``: one of the evaluate methods); only ``method`` (``{method: uniform}``): each row
            is compared with that method of its own variant; None: the first variant and its first method.
        seed_keys: grid keys that repeat a variant rather than change it (training seeds): the table
            gives mean ± std over them.
        test_after_fit: run ``test`` on each trained model (its metrics go into ``models/<hash>/model.json``).
        executor: ``{name: local, workers: N}`` (N cells at a time, each its own process when N > 1) or
            ``{name: slurm, parameters: {...}}`` (submitit job arrays; ``parameters`` are those of
            ``submitit.AutoExecutor.update_parameters``, e.g. ``slurm_partition``, ``timeout_min``,
            ``gpus_per_node``, ``cpus_per_task``, ``slurm_array_parallelism``; ``cluster: debug`` runs the
            jobs in this process, as the tests do).
        wandb: log each cell to an offline W&B run grouped by ``name`` (fits through their logger).
        generate_workers: Blender processes of one dataset's generation.
    """

    name: str
    out_dir: str
    fit: str | None = None
    evaluate: str | None = None
    grid: dict[str, list[Any]] = dataclasses.field(default_factory=dict)
    zip: list[dict[str, list[Any]]] = dataclasses.field(default_factory=list)
    fixed: dict[str, Any] = dataclasses.field(default_factory=dict)
    reference: dict[str, Any] | None = None
    seed_keys: list[str] = dataclasses.field(default_factory=lambda: list(DEFAULT_SEED_KEYS))
    test_after_fit: bool = False
    executor: dict[str, Any] = dataclasses.field(default_factory=lambda: {"name": "local", "workers": 1})
    wandb: bool = True
    generate_workers: int = 2

    def __post_init__(self) -> None:
        if self.fit is None and self.evaluate is None:
            raise SweepError("sweep: set fit (a fit config), evaluate (an evaluate config) or both")
        for key in ("fit", "evaluate"):
            path = getattr(self, key)
            if path is not None and not Path(path).is_file():
                raise SweepError(f"sweep: {key}: {path} does not exist")
        if self.evaluate is not None:  # the evaluate config's own keys, at every depth, before any cell runs
            from pun_lightning.app.evaluate import EvaluateConfig

            try:
                check_keys(EvaluateConfig, read_yaml(self.evaluate) or {}, "")
            except (SettingsError, ConfigFileError) as error:
                raise SweepError(f"sweep: {self.evaluate}: {error}") from None
        groups = [{key: values} for key, values in self.grid.items()] + list(self.zip)
        seen: set[str] = set()
        for group in groups:
            if not isinstance(group, dict) or not group:
                raise SweepError(f"sweep: zip: each group is a non-empty mapping of keys to lists, got {group!r}")
            lengths = set()
            for key, values in group.items():
                if key in seen:
                    raise SweepError(f"sweep: {key} is swept twice (grid and zip, or two zip groups)")
                seen.add(key)
                self._check_key(key)
                if not isinstance(values, list) or not values:
                    raise SweepError(f"sweep: {key}: expected a non-empty list of values, got {values!r}")
                lengths.add(len(values))
            if len(lengths) > 1:
                raise SweepError(
                    f"sweep: zip group {sorted(group)} has lists of different lengths "
                    f"{[len(v) for v in group.values()]}; zipped keys change together"
                )
        for key in self.fixed:
            if key in seen:
                raise SweepError(f"sweep: {key} is both fixed and swept")
            self._check_key(key)
        problem = executor_problem(self.executor)
        if problem is not None:
            raise SweepError(f"sweep: {problem}")
        unswept = [key for key in self.seed_keys if key not in seen and key not in DEFAULT_SEED_KEYS]
        if unswept:  # a typo (fit.seed_everyting) left the real seed key a variant: a table of one-seed rows
            raise SweepError(f"sweep: seed_keys: {unswept} are not swept keys ({sorted(seen)})")
        if self.reference is not None:
            self._check_reference_method()
            self.reference_variant()  # must name exactly one variant

    def _check_reference_method(self) -> None:
        """The reference's ``method`` is a method, and one the sweep's evaluations run where that is known
        (a ``methods`` of the evaluate config or of ``fixed``, not swept): ``{method: nosuch}`` gave a
        table with no reference."""
        method = (self.reference or {}).get("method")
        if method is None:
            return
        from pun_lightning.avs.methods import parse_method

        try:
            parse_method(method)
        except ValueError as error:
            raise SweepError(f"sweep: reference: {error}") from None
        if "evaluate.methods" in self.grid or any("evaluate.methods" in group for group in self.zip):
            return
        methods = self.fixed.get("evaluate.methods")
        if methods is None and self.evaluate is not None:
            from pun_lightning.app.evaluate.config import DEFAULT_METHODS

            methods = (read_yaml(self.evaluate) or {}).get("methods", list(DEFAULT_METHODS))
        if methods is not None and method not in methods:
            raise SweepError(f"sweep: reference: method {method!r} is not one of the methods the cells run {methods}")

    def _check_key(self, key: str) -> None:
        stage, _, rest = key.partition(".")
        if stage not in STAGES or not rest:
            raise SweepError(
                f"sweep: {key}: a key starts with one of {[s + '.' for s in STAGES]} (the config it changes)"
            )
        if stage == "evaluate":
            if self.evaluate is None:
                raise SweepError(f"sweep: {key}: the sweep has no evaluate config")
            from pun_lightning.app.evaluate import EvaluateConfig

            try:  # every level: evaluate.policy.treshold was taken, and gave a table of identical rows
                check_key_path(EvaluateConfig, rest, "evaluate")
            except SettingsError as error:
                raise SweepError(f"sweep: {key}: {error}") from None
            if rest.split(".")[0] in ("out_dir", "ckpt") and self.fit is not None:
                raise SweepError(f"sweep: {key}: set by the sweep (each cell's folder and model)")
        elif self.fit is None:
            raise SweepError(f"sweep: {key}: the sweep has no fit config")
        elif stage == "generate":
            if self.generate_config() is None:
                raise SweepError(f"sweep: {key}: the fit config {self.fit} has no data.generate_config to change")
            from data_gen.config import GenerateConfig

            fields = {field.name for field in dataclasses.fields(GenerateConfig)} - {"out_dir"}
            if rest.split(".")[0] not in fields:
                raise SweepError(f"sweep: {key}: {rest.split('.')[0]!r} is not a data config key ({sorted(fields)})")

    def generate_config(self) -> str | None:
        """The data_gen config that the fit config (or a file it includes) names in ``data.generate_config``."""
        if self.fit is None:
            return None
        value = fit_value(Path(self.fit), ("data", "generate_config"))
        return None if value in (None, "null") else str(value)

    def variants(self) -> list[dict[str, Any]]:
        """Every cell's overrides, in grid order (the last key changes fastest)."""
        axes = [[{key: value} for value in values] for key, values in self.grid.items()]
        axes += [
            [dict(zip(group, values, strict=True)) for values in zip(*group.values(), strict=True)]
            for group in self.zip
        ]
        return [
            {key: value for part in combination for key, value in part.items()}
            for combination in itertools.product(*axes)
        ]

    @property
    def reference_per_variant(self) -> bool:
        """Whether the reference names only a method, compared within each variant."""
        return self.reference is not None and set(self.reference) == {"method"}

    def reference_variant(self) -> tuple[dict[str, Any] | None, str | None]:
        """The reference's overrides (without seed keys; None when ``reference_per_variant``) and method."""
        reference = dict(self.reference or {})
        method = reference.pop("method", None)
        if self.reference_per_variant:
            return None, method
        variants = []  # distinct, in grid order
        for cell in self.variants():
            variant = variant_of(cell, self.seed_keys)
            if variant not in variants:
                variants.append(variant)
        keys = list(variants[0])
        unknown = sorted(set(reference) - set(keys))
        if unknown:
            raise SweepError(f"sweep: reference: {unknown} are not swept keys ({keys})")
        matches = [variant for variant in variants if all(variant[key] == value for key, value in reference.items())]
        if len(matches) != 1:
            raise SweepError(f"sweep: reference: {self.reference} matches {len(matches)} variants; "
                             f"name one value for each of {keys}")  # fmt: skip
        return matches[0], method


def variant_of(overrides: dict[str, Any], seed_keys) -> dict[str, Any]:
    """A cell's overrides without its repetition keys: the table row it belongs to."""
    return {key: value for key, value in overrides.items() if key not in seed_keys}


def stable_hash(value: Any) -> str:
    """12 hex digits of the SHA-256 of ``value``'s canonical JSON."""
    return hashlib.sha256(json.dumps(value, sort_keys=True, default=str).encode()).hexdigest()[:12]


def split_overrides(overrides: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """``{"fit.data.metric": "ssim"}`` → ``{"generate": {}, "fit": {"data.metric": "ssim"}, "evaluate": {}}``."""
    parts: dict[str, dict[str, Any]] = {stage: {} for stage in STAGES}
    for key, value in overrides.items():
        stage, _, rest = key.partition(".")
        parts[stage][rest] = value
    return parts


def set_dotted(data: dict[str, Any], key: str, value: Any) -> dict[str, Any]:
    """A copy of ``data`` with ``key`` (``policy.threshold``) set, nested mappings made where missing."""
    data = copy.deepcopy(data)
    node = data
    *parents, last = key.split(".")
    for part in parents:
        child = node.get(part)
        if child is None:
            child = node[part] = {}
        if not isinstance(child, dict):
            raise SweepError(f"sweep: {key}: {part!r} is {child!r}, not a mapping")
        node = child
    node[last] = value
    return data


def config_text(path: Path) -> str:
    """A config file's text with the texts of the files it includes (a top-level ``config:`` key,
    resolved relative to the file, as LightningCLI does), for the content hash of a fit."""
    text = path.read_text()
    data = yaml.safe_load(text) or {}
    includes = data.get("config") if isinstance(data, dict) else None
    for include in [includes] if isinstance(includes, str) else includes or []:
        text += "\n" + config_text(path.parent / include)
    return text


def fit_value(path: Path, keys: tuple[str, ...]) -> Any:
    """A value of a LightningCLI config, as a dotted key (``data.generate_config: x``) or nested, in the
    file itself or else in the files it includes."""
    data = yaml.safe_load(path.read_text()) or {}
    dotted = ".".join(keys)
    if dotted in data:
        return data[dotted]
    node: Any = data
    for key in keys:
        node = node.get(key) if isinstance(node, dict) else None
    if node is not None:
        return node
    includes = data.get("config")
    for include in reversed([includes] if isinstance(includes, str) else includes or []):
        value = fit_value(path.parent / include, keys)
        if value is not None:
            return value
    return None


def _merged(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    """``over`` on ``base``: mappings merge key by key, any other value replaces."""
    merged = dict(base)
    for key, value in over.items():
        both = isinstance(value, dict) and isinstance(merged.get(key), dict)
        merged[key] = _merged(merged[key], value) if both else value
    return merged


def read_with_includes(path: Path, chain: tuple[Path, ...] = ()) -> dict[str, Any]:
    """A sweep config file with its ``include`` (a file or a list, relative to it) merged underneath:
    the included files are the base, in order, and this file's keys override them (mappings merge key
    by key: ``executor: {parameters: {slurm_array_parallelism: 6}}`` changes one Slurm setting)."""
    if path.resolve() in chain:
        raise SweepError(f"sweep: {path}: includes itself ({' → '.join(str(p) for p in (*chain, path.resolve()))})")
    if not path.is_file():
        raise SweepError(f"sweep: {chain[-1] if chain else '--config'}: include {path} does not exist")
    try:
        data = read_yaml(path) or {}
    except ConfigFileError as error:  # not YAML, or a key set twice: one line naming the file
        raise SweepError(f"sweep: {error}") from None
    if not isinstance(data, dict):
        raise SweepError(f"sweep: {path}: expected a mapping of sweep keys, got {type(data).__name__}")
    includes = data.pop("include", None)
    base: dict[str, Any] = {}
    for include in [includes] if isinstance(includes, str) else includes or []:
        base = _merged(base, read_with_includes(path.parent / include, (*chain, path.resolve())))
    return _merged(base, data)


def load_sweep_config(path: str | Path, **overrides: Any) -> SweepConfig:
    """Read a sweep config (with its includes, ``read_with_includes``); unknown keys are refused with
    the list of valid ones."""
    path = Path(path)
    if not path.is_file():
        raise SweepError(f"sweep: --config {path} does not exist")
    data = {**read_with_includes(path), **overrides}
    try:
        unknown_keys(SweepConfig, data, str(path))
    except SettingsError as error:
        raise SweepError(str(error)) from None
    missing = [name for name in ("name", "out_dir") if name not in data]
    if missing:
        raise SweepError(f"{path}: a sweep config needs {missing} (an included file only supplies shared keys)")
    return SweepConfig(**data)
