"""UMap sources for selection, wired from the other layers: a trained UPNet, and the oracle's true maps.

``load_model_umaps`` rebuilds ``UPNet`` and its image transform from a ``fit`` checkpoint (training)
for ``pun_lightning.avs.selectors.ModelUMaps``; ``make_oracle`` gives ``OracleUMaps`` the NUM labels'
function (``data_gen.labels``), so ``pun-oracle`` scores views exactly as the dataset does.
"""

from __future__ import annotations

import inspect
from pathlib import Path
from typing import Any

from data_gen.labels import UMapLabeler
from pun_lightning.avs.selectors import ModelUMaps, OracleUMaps
from pun_lightning.formats.checkpoints import read_checkpoint
from pun_lightning.formats.shards import MANIFEST_FILE
from pun_lightning.metrics import ImageMetrics
from pun_lightning.training import NUMDataModule, UPNet


def _init_args(cls, hparams) -> dict[str, Any]:
    """The hyperparameters ``cls`` accepts (LightningCLI also stores an ``_instantiator`` entry)."""
    accepted = inspect.signature(cls).parameters
    return {key: value for key, value in dict(hparams).items() if key in accepted}


def load_model_umaps(path: str | Path, device: str = "cpu", fuse_cpu: bool = False) -> ModelUMaps:
    """UPNet predictions from a ``fit`` checkpoint (read once); the transform comes from its data settings."""
    checkpoint = read_checkpoint(path)
    data_hparams = checkpoint.get("datamodule_hyper_parameters")
    if data_hparams is None:
        raise ValueError(f"{path}: no data module settings in the checkpoint (was it written by `fit`?)")
    model = UPNet(**_init_args(UPNet, checkpoint["hyper_parameters"]))
    model.load_state_dict(checkpoint["state_dict"])
    transform = NUMDataModule(**_init_args(NUMDataModule, data_hparams)).transform()
    return ModelUMaps(model.to(device).eval(), transform, dict(data_hparams), fuse_cpu)


def training_objects(model: ModelUMaps) -> tuple[frozenset[str], Path] | None:
    """The objects (``category/instance_id``, as shards and banks name them) the model was fitted on
    (``NUMDataModule.train_objects``: its dataset's train split, or the part of it that
    ``data.train_objects_per_category`` kept), with that dataset's manifest; None when the dataset
    (its ``data.root``, as the checkpoint records it) is not on this machine."""
    root = model.data_hparams.get("root")
    if root is None or not (Path(root) / MANIFEST_FILE).is_file():
        return None
    data = NUMDataModule(**_init_args(NUMDataModule, model.data_hparams))
    return frozenset(data.train_objects()), Path(root) / MANIFEST_FILE


def make_oracle(metric: str = "psnr", nside: int = 2, lpips_weights: str | None = None) -> OracleUMaps:
    """True UMaps at observed views, from the NUM labels' function (default synthesizer and metrics)."""
    return OracleUMaps(UMapLabeler(metrics=ImageMetrics(lpips_weights)), metric, nside)
