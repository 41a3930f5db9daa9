"""UPNet: one image in, one uncertainty map (a value per anchor view) out (PROTOCOL §3).

A timm backbone (the paper: ``vit_small_patch16_224``, ImageNet-pretrained) with a linear head on
the class token (timm's ``num_classes``), trained with MSE on the raw metric vector. Optionally the
targets are standardised per anchor with train-split statistics, which are stored in the
checkpoint; predictions are always returned in raw metric units.
"""

from __future__ import annotations

import inspect
import warnings
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import lightning.pytorch as pl
import torch
from torch import nn
from torchmetrics import MeanMetric, MeanSquaredError, MetricCollection, PearsonCorrCoef
from torchmetrics.functional import pearson_corrcoef, spearman_corrcoef

from pun_lightning.formats.checkpoints import load_torch_file
from pun_lightning.metrics import check_metric
from pun_lightning.training.datamodule import NUMDataModule

#: The checkpoint entry that names the logger run (W&B id, CSV version) that wrote the checkpoint.
LOGGER_VERSION_KEY = "logger_version"


class PerMapCorrelation(MeanMetric):
    """Mean over samples of the correlation between a predicted and a true map (Pearson or Spearman).

    ``skip_input_anchor``: leave out anchor 0, the input view itself (``view_anchors``), which is always
    the most certain anchor and so inflates a per-map correlation."""

    def __init__(self, kind: str = "pearson", skip_input_anchor: bool = False, **kwargs: Any):
        super().__init__(**kwargs)
        self.correlation = pearson_corrcoef if kind == "pearson" else spearman_corrcoef
        self.first = 1 if skip_input_anchor else 0

    def update(self, prediction: torch.Tensor, target: torch.Tensor) -> None:  # (B, K) each
        prediction, target = prediction[:, self.first :], target[:, self.first :]
        values = self.correlation(prediction.T.float(), target.T.float())  # one value per map
        super().update(values[torch.isfinite(values)])


class PooledPearson(PearsonCorrCoef):
    """Pearson correlation over all anchor values of all maps (the paper's 0.82)."""

    def update(self, prediction: torch.Tensor, target: torch.Tensor) -> None:
        super().update(prediction.reshape(-1).float(), target.reshape(-1).float())


def _split_metrics() -> MetricCollection:
    return MetricCollection(
        {
            "mse": MeanSquaredError(),
            "rmse": MeanSquaredError(squared=False),
            "pearson": PooledPearson(),
            "pearson_per_map": PerMapCorrelation("pearson"),
            "pearson_per_map_no_input": PerMapCorrelation("pearson", skip_input_anchor=True),
            "spearman_per_map": PerMapCorrelation("spearman"),
        }
    )


def _create_backbone(name: str, pretrained: bool, outputs: int, kwargs: dict[str, Any], image_size: int | None):
    """``timm.create_model`` with ``img_size`` = ``image_size`` where the model takes an input size (ViTs);
    a CNN, which takes any size, is made without it."""
    import timm  # deferred, as in NUMDataModule.input_transform

    if image_size is not None:
        if kwargs.get("img_size", image_size) != image_size:
            raise ValueError(f"model.backbone_kwargs.img_size={kwargs['img_size']} but data.image_size={image_size}; "
                             "leave img_size out (it follows data.image_size)")  # fmt: skip
        try:
            sized = {**kwargs, "img_size": image_size}
            return timm.create_model(name, pretrained=pretrained, num_classes=outputs, **sized)
        except TypeError as error:
            if "img_size" not in str(error):
                raise
    return timm.create_model(name, pretrained=pretrained, num_classes=outputs, **kwargs)


def create_backbone(name: str, pretrained: bool, outputs: int, kwargs: dict[str, Any], image_size: int | None):
    """``_create_backbone``, with a model timm does not know refused naming ``model.backbone``."""
    import timm

    if not timm.is_model(name):
        close = timm.list_models(f"*{name.split('_')[0]}*")[:5] if name else []
        raise ValueError(f"model.backbone: timm has no model {name!r}" + (f" (close: {close})" if close else ""))
    return _create_backbone(name, pretrained, outputs, kwargs, image_size)


class UPNet(pl.LightningModule):
    """The uncertainty-prediction network.

    Args:
        backbone: a timm model name (default the paper's ``vit_small_patch16_224``).
        num_anchors: UMap length (12, 48 or 108); checked against the data at fit time.
        metric: the target metric (only for logs and direction; the loss is the same).
        pretrained: load timm's pretrained weights (needs the network or a filled timm cache).
        pretrained_path: a local weights file for the backbone, in place of timm's download (the
            offline way to pretrain: nothing is downloaded whatever ``pretrained`` says); the head is
            always new. A model reloaded from a checkpoint is built with neither (``from_checkpoint``):
            its state dict holds every weight.
        backbone_kwargs: extra ``timm.create_model`` arguments (e.g. ``patch_size`` for small CPU models).
        image_size: the input side in pixels, for a backbone that takes one (a ViT's ``img_size``); the
            CLI links it to ``data.image_size``. None: the backbone's own (224 for the paper's ViT-S/16).
        lr, weight_decay: AdamW settings (paper: 1e-4 and 1e-4).
        standardize_targets: train on per-anchor standardised targets (statistics from the train split).
        warmup_epochs: linear warm-up epochs (0: none).
        cosine: cosine decay to 0 over the run after warm-up (the paper uses no scheduler).
    """

    def __init__(
        self,
        backbone: str = "vit_small_patch16_224",
        num_anchors: int = 48,
        metric: str = "psnr",
        pretrained: bool = False,
        pretrained_path: str | None = None,
        backbone_kwargs: dict[str, Any] | None = None,
        lr: float = 1e-4,
        weight_decay: float = 1e-4,
        standardize_targets: bool = False,
        warmup_epochs: int = 0,
        cosine: bool = False,
        image_size: int | None = None,
    ):
        super().__init__()
        self.save_hyperparameters()
        check_metric(metric)
        checks = (
            ("lr", lr, lr > 0),
            ("weight_decay", weight_decay, weight_decay >= 0),
            ("warmup_epochs", warmup_epochs, isinstance(warmup_epochs, int) and warmup_epochs >= 0),
            ("num_anchors", num_anchors, isinstance(num_anchors, int) and num_anchors >= 1),
        )
        for key, value, ok in checks:
            if isinstance(value, bool) or not ok:
                raise ValueError(f"model.{key}: {value!r} is not a valid value")
        download = pretrained and pretrained_path is None
        self.net = create_backbone(backbone, download, num_anchors, dict(backbone_kwargs or {}), image_size)
        if pretrained_path is not None:
            self._load_backbone(Path(pretrained_path))
        self.register_buffer("target_mean", torch.zeros(num_anchors))
        self.register_buffer("target_std", torch.ones(num_anchors))
        self.register_buffer("statistics_set", torch.tensor(False))
        # ModuleDict keys must not shadow Module attributes ("train"), hence the prefix.
        self.metrics = nn.ModuleDict(
            {f"split_{stage}": _split_metrics() for stage in ("train", "val", "test", "heldout")}
        )
        self.loss = nn.MSELoss()

    #: The hyperparameters that fetch weights (timm's download, a local file): a model rebuilt from a
    #: checkpoint is made without them, since its state dict holds every weight (``from_checkpoint``).
    PRETRAINING_KEYS = ("pretrained", "pretrained_path")

    @classmethod
    def from_checkpoint(cls, checkpoint: Mapping[str, Any]) -> UPNet:
        """The model of a ``fit`` checkpoint (the dict ``read_checkpoint`` gives), on the CPU. It never
        downloads and never reads the file it was pretrained from: it is built with ``pretrained`` off
        and no ``pretrained_path``, then takes the checkpoint's weights; its ``hparams`` are the
        checkpoint's."""
        accepted = inspect.signature(cls).parameters
        saved = {key: value for key, value in dict(checkpoint["hyper_parameters"]).items() if key in accepted}
        model = cls(**{**saved, "pretrained": False, "pretrained_path": None})
        model.load_state_dict(checkpoint["state_dict"])
        model.hparams.update({key: saved[key] for key in cls.PRETRAINING_KEYS if key in saved})
        return model

    def _load_backbone(self, path: Path) -> None:
        state = load_torch_file(path, "model.pretrained_path:")
        state = state.get("state_dict", state) if isinstance(state, dict) else state
        head = self.net.get_classifier()
        head_keys = {f"head.{name}" for name, _ in head.named_parameters()} | {
            f"fc.{name}" for name, _ in head.named_parameters()
        }
        state = {key: value for key, value in state.items() if key not in head_keys}
        missing, unexpected = self.net.load_state_dict(state, strict=False)
        missing = [key for key in missing if key not in head_keys]
        if missing or unexpected:
            raise ValueError(
                f"model.pretrained_path: {path} does not match backbone {self.hparams.backbone!r}: "
                f"missing {missing[:3]}, unexpected {unexpected[:3]}"
            )

    # -- data checks and statistics --------------------------------------------------------------

    def setup(self, stage: str) -> None:
        datamodule = getattr(self.trainer, "datamodule", None) if self._trainer is not None else None
        if datamodule is None:
            return
        if datamodule.num_anchors != self.hparams.num_anchors:
            raise ValueError(
                f"model.num_anchors={self.hparams.num_anchors} but data.nside={datamodule.hparams.nside} gives "
                f"{datamodule.num_anchors} anchors; set model.num_anchors: {datamodule.num_anchors}"
            )
        if stage == "fit" and self.hparams.standardize_targets and not bool(self.statistics_set):
            mean, std = datamodule.target_statistics()
            self.target_mean.copy_(mean)
            self.target_std.copy_(std)
            self.statistics_set.fill_(True)

    # -- forward and steps -----------------------------------------------------------------------

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        """(B, 3, H, W) normalised images → (B, K) UMaps in raw metric units."""
        return self.net(images) * self.target_std + self.target_mean

    def fused_for_cpu(self, example: torch.Tensor) -> Callable[[torch.Tensor], torch.Tensor]:
        """``forward`` with the backbone fused for CPU inference at ``example``'s shape (``onednn_fused``)."""
        net = onednn_fused(self.net, example)
        std, mean = self.target_std.detach().clone(), self.target_mean.detach().clone()
        return lambda images: net(images) * std + mean

    def _shared_step(self, batch: dict[str, Any], stage: str) -> torch.Tensor:
        standardized = self.net(batch["image"])
        target = batch["target"]
        loss = self.loss(standardized, (target - self.target_mean) / self.target_std)
        prediction = standardized.detach() * self.target_std + self.target_mean
        batch_size = target.shape[0]
        self.log(f"{stage}/loss", loss, batch_size=batch_size, prog_bar=stage != "test", sync_dist=stage != "train")
        self.metrics[f"split_{stage}"].update(prediction, target)
        return loss

    def training_step(self, batch, batch_idx):
        return self._shared_step(batch, "train")

    def validation_step(self, batch, batch_idx):
        self._shared_step(batch, "val")

    def test_step(self, batch, batch_idx, dataloader_idx: int = 0):
        """Loader ``i`` is the datamodule's ``test_splits[i]``; without a NUM datamodule, 0 is ``test``
        and 1 ``heldout``."""
        datamodule = self.trainer.datamodule if self._trainer is not None else None
        splits = datamodule.test_splits if isinstance(datamodule, NUMDataModule) else ["test", "heldout"]
        self._shared_step(batch, splits[dataloader_idx])

    def predict_step(self, batch, batch_idx, dataloader_idx: int = 0):
        return {"key": batch["key"], "umap": self(batch["image"])}

    def _log_epoch(self, stage: str) -> None:
        values = self.metrics[f"split_{stage}"].compute()
        self.log_dict({f"{stage}/{name}": value for name, value in values.items()}, sync_dist=True)
        self.metrics[f"split_{stage}"].reset()

    def on_train_epoch_end(self) -> None:
        self._log_epoch("train")

    def on_save_checkpoint(self, checkpoint: dict) -> None:
        """Record the logger run (W&B id, CSV version) that wrote it, so ``fit --ckpt_path last``
        continues that run (``pun_lightning.app.resume``)."""
        logger = self.trainer.logger if self._trainer is not None else None
        checkpoint[LOGGER_VERSION_KEY] = None if logger is None else logger.version

    def on_validation_epoch_end(self) -> None:
        self._log_epoch("val")

    def on_test_epoch_end(self) -> None:
        for stage in ("test", "heldout"):
            if self.metrics[f"split_{stage}"].mse.total > 0:
                self._log_epoch(stage)

    def configure_optimizers(self):
        optimizer = torch.optim.AdamW(self.parameters(), lr=self.hparams.lr, weight_decay=self.hparams.weight_decay)
        if not self.hparams.warmup_epochs and not self.hparams.cosine:
            return optimizer
        total = max(1, int(self.trainer.estimated_stepping_batches))
        steps_per_epoch = max(1, total // max(1, self.trainer.max_epochs or 1))
        warmup = self.hparams.warmup_epochs * steps_per_epoch

        def factor(step: int) -> float:
            if step < warmup:
                return (step + 1) / warmup
            if not self.hparams.cosine:
                return 1.0
            progress = (step - warmup) / max(1, total - warmup)
            return 0.5 * (1.0 + float(torch.cos(torch.tensor(progress * torch.pi))))

        scheduler = torch.optim.lr_scheduler.LambdaLR(optimizer, factor)
        return {"optimizer": optimizer, "lr_scheduler": {"scheduler": scheduler, "interval": "step"}}


def onednn_fused(model: nn.Module, example: torch.Tensor) -> torch.jit.ScriptModule:
    """``model`` (a plain module, not a LightningModule) for CPU inference at ``example``'s shape:
    traced, frozen and fused with oneDNN Graph.

    TorchScript's oneDNN Graph fuser joins each linear layer with its bias, GELU or residual add
    and uses oneDNN's matmul kernels; on the 2-core AMD CPU this project is tested on, a ViT-S/16 at
    224 px takes about 120 ms a pass instead of 150 ms (``python benchmarks/policy.py``), with
    outputs within 1e-5 of eager. The weights are copied in: retrace after training. TorchScript is
    deprecated upstream, so this is opt-in (``UPNet.fused_for_cpu``, ``ModelUMaps(fuse_cpu=True)``)
    and its warnings are silenced here; the fuser flag is switched on only while the fused graph is
    built.
    """
    if example.device.type != "cpu":
        raise ValueError(f"onednn_fused: the example is on {example.device}; oneDNN fusion is for the CPU")
    with warnings.catch_warnings(), torch.no_grad():
        warnings.simplefilter("ignore", FutureWarning)  # torch.jit.trace / freeze: deprecated upstream
        warnings.simplefilter("ignore", torch.jit.TracerWarning)
        traced = torch.jit.freeze(torch.jit.trace(model.eval(), example))
        enabled = torch.jit.onednn_fusion_enabled()
        torch.jit.enable_onednn_fusion(True)
        try:
            for _ in range(2):  # the profiling executor optimises (and fuses) on the second call
                traced(example)
        finally:
            torch.jit.enable_onednn_fusion(enabled)
    return traced
