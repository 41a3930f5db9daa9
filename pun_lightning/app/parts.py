"""The parts of a selection, wired from the other layers: one place for ``evaluate``, ``select``,
``next-view`` and the rollout callback.

- ``resolve_checkpoint``: a checkpoint path or glob → the newest file.
- ``load_model_umaps`` rebuilds ``UPNet`` and its image transform from a ``fit`` checkpoint (training)
  for ``pun_lightning.avs.selectors.ModelUMaps``.
- ``make_oracle`` gives ``OracleUMaps`` the NUM labels' function (``data_gen.labels``) with the model's
  dataset's synthesizer, so ``pun-oracle`` scores views exactly as the dataset does.
- ``selection_parts``: the model and the oracle the methods need (``SelectorParts``), by one rule
  (UPNet runs on ``radiance_field.device``, the selection's one device key):
  the oracle maps the checkpoint's metric at the checkpoint's anchors (``oracle_nside`` overrides),
  with its dataset's synthesizer; without a checkpoint, the policy's metric (else PSNR) at nside 2
  and the default synthesizer.
- ``mesh_object_scale``: the scale a mesh file is rendered at (docs/avs.md, "The object's scale").
"""

from __future__ import annotations

import glob
import inspect
import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from data_gen.config import load_class
from data_gen.labels import UMapLabeler
from data_gen.synthesize import Synthesizer
from pun_lightning.avs.methods import SelectorParts, get_method
from pun_lightning.avs.radiance_field import RadianceFieldConfig
from pun_lightning.avs.selectors import ModelUMaps, OracleUMaps
from pun_lightning.devices import require_device
from pun_lightning.formats.checkpoints import read_checkpoint
from pun_lightning.formats.shards import MANIFEST_FILE
from pun_lightning.geometry import DEFAULT_OBJECT_SCALE, nside_for_num_anchors
from pun_lightning.metrics import ImageMetrics


def _init_args(cls, hparams) -> dict[str, Any]:
    """The hyperparameters ``cls`` accepts (LightningCLI also stores an ``_instantiator`` entry)."""
    accepted = inspect.signature(cls).parameters
    return {key: value for key, value in dict(hparams).items() if key in accepted}


def load_model_umaps(path: str | Path, device: str = "cpu", fuse_cpu: bool = False) -> ModelUMaps:
    """UPNet predictions from a ``fit`` checkpoint (read once), on ``device`` (refused in one line when
    this machine has none: ``require_device``); the transform comes from its data settings. The model is
    rebuilt without its pretrained weights (``UPNet.from_checkpoint``): nothing is downloaded."""
    from pun_lightning.training import NUMDataModule, UPNet  # Lightning: only when a model is loaded

    device = require_device(device, "radiance_field.device (UPNet runs there too)")
    checkpoint = read_checkpoint(path)
    data_hparams = checkpoint.get("datamodule_hyper_parameters")
    if data_hparams is None:
        raise ValueError(f"{path}: no data module settings in the checkpoint (was it written by `fit`?)")
    model = UPNet.from_checkpoint(checkpoint)
    transform = NUMDataModule(**_init_args(NUMDataModule, data_hparams)).input_transform()
    return ModelUMaps(model.to(device).eval(), transform, dict(data_hparams), fuse_cpu)


def training_objects(model: ModelUMaps) -> tuple[frozenset[str], Path] | None:
    """The objects (``category/instance_id``, as shards and banks name them) the model was fitted on
    (``NUMDataModule.train_objects``: its dataset's train split, or the part of it that
    ``data.train_objects_per_category`` kept), with that dataset's manifest; None when the dataset
    (its ``data.root``, as the checkpoint records it) is not on this machine."""
    root = model.data_hparams.get("root")
    if root is None or not (Path(root) / MANIFEST_FILE).is_file():
        return None
    from pun_lightning.training import NUMDataModule

    data = NUMDataModule(**_init_args(NUMDataModule, model.data_hparams))
    return frozenset(data.train_objects()), Path(root) / MANIFEST_FILE


def resolve_checkpoint(pattern: str) -> str:
    """The newest file matching ``pattern`` (a path or a glob)."""
    matches = [path for path in glob.glob(pattern, recursive=True) if os.path.isfile(path)]
    if not matches:
        raise FileNotFoundError(f"ckpt: nothing matches {pattern!r} (train first: python -m pun_lightning fit ...)")
    return max(matches, key=os.path.getmtime)


def dataset_config(data_hparams: Mapping[str, Any]) -> dict[str, Any]:
    """The generation config of a model's dataset (its manifest's), or {} when the dataset is not here."""
    manifest = Path(data_hparams.get("root") or "") / MANIFEST_FILE
    if data_hparams and manifest.is_file():
        return json.loads(manifest.read_text()).get("config", {})
    return {}


def mesh_object_scale(data_hparams: Mapping[str, Any], override: float | None = None) -> float:
    """The bounding-box diagonal a mesh file is scaled to: ``override``, else the model's dataset's
    ``objects.scale`` (1.0 for a dataset generated before the scale was recorded, the framing then),
    else ``DEFAULT_OBJECT_SCALE``. (A view bank's scale is its own: ``BankEnvironment.object_scale``.)"""
    if override is not None:
        return override
    config = dataset_config(data_hparams)
    if not config:
        return DEFAULT_OBJECT_SCALE
    return float(config.get("objects", {}).get("scale", 1.0))


def make_oracle(metric: str = "psnr", nside: int = 2, lpips_weights: str | None = None,
                data_hparams: Mapping[str, Any] | None = None) -> OracleUMaps:  # fmt: skip
    """True UMaps at observed views, from the NUM labels' function with the synthesizer of the model's
    dataset (``data_hparams``: its manifest's ``synthesizer`` and ``synthesizer_args``; the default
    ``DepthSplatSynthesizer`` when there is none)."""
    config = dataset_config(data_hparams or {})
    synthesizer = None
    if config.get("synthesizer"):
        synthesizer = load_class(config["synthesizer"], Synthesizer)(**config.get("synthesizer_args") or {})
    return OracleUMaps(UMapLabeler(synthesizer, metrics=ImageMetrics(lpips_weights)), metric, nside)


def selection_parts(methods: Sequence[str], ckpt: str | None = None, *, policy: Mapping[str, Any] | None = None,
                    radiance_field: RadianceFieldConfig | None = None, oracle_nside: int | None = None,
                    lpips_weights: str | None = None, fuse_cpu: bool = False,
                    data: bool = False) -> SelectorParts:  # fmt: skip
    """What ``methods`` need, by the rule of the module docstring. The checkpoint (a path or glob) is
    loaded as a model when a method needs one, and read (once) for its metric, anchors and data
    settings when only the oracle does, or when ``data`` asks for the settings of the model's data
    (a mesh file is rendered with them)."""
    needs = {get_method(spec).needs for spec in methods}
    checkpoint = resolve_checkpoint(ckpt) if ckpt and (data or needs & {"model", "oracle"}) else None
    if "model" in needs and checkpoint is None:
        model_methods = [spec for spec in methods if get_method(spec).needs == "model"]
        raise ValueError(f"methods {model_methods} need a UPNet checkpoint: set ckpt (--ckpt)")
    device = radiance_field.device if radiance_field is not None else "cpu"
    model = load_model_umaps(checkpoint, device, fuse_cpu) if "model" in needs else None
    if model is not None:
        metric, anchors, data_hparams = model.metric, model.num_anchors, model.data_hparams
    elif checkpoint is not None:
        saved = read_checkpoint(checkpoint)
        metric, anchors = saved["hyper_parameters"].get("metric", "psnr"), saved["hyper_parameters"].get("num_anchors")
        data_hparams = saved.get("datamodule_hyper_parameters") or {}
    else:
        metric, anchors, data_hparams = (policy or {}).get("metric", "psnr"), None, {}
    oracle = None
    if "oracle" in needs:
        nside = oracle_nside or (nside_for_num_anchors(anchors) if anchors else 2)
        oracle = make_oracle(metric, nside, lpips_weights, data_hparams)
    return SelectorParts(model, oracle, dict(policy or {}), radiance_field, checkpoint, dict(data_hparams))
