"""``UMapPlots``: predicted vs ground-truth UMaps of a few validation samples, each validation epoch.

Per epoch it draws, for the first ``num_samples`` validation samples, both maps in polar
coordinates (``pun_lightning.plots``) and a scatter plot of predicted against true values over the
whole first validation batch with its Pearson r. Figures are saved as PNG under
``<log_dir>/umaps/epoch=NNN/`` and, with a W&B logger, logged as images.
"""

from __future__ import annotations

from pathlib import Path

import lightning.pytorch as pl
import numpy as np
import torch
from lightning.pytorch.loggers import WandbLogger
from lightning.pytorch.utilities import rank_zero_only
from typing_extensions import override

from pun_lightning.geometry import nside_for_num_anchors, view_anchors
from pun_lightning.plots import new_figure, save_figure, umap_comparison_figure


class UMapPlots(pl.Callback):
    """Args:
    num_samples: validation samples drawn as polar UMap pairs.
    every_n_epochs: draw on every n-th validation epoch.
    """

    def __init__(self, num_samples: int = 4, every_n_epochs: int = 1):
        self.num_samples = num_samples
        self.every_n_epochs = every_n_epochs
        self._batch = None

    @override
    def on_validation_batch_end(self, trainer, pl_module, outputs, batch, batch_idx, dataloader_idx=0) -> None:
        if batch_idx == 0:
            self._batch = batch

    @override
    @rank_zero_only
    def on_validation_epoch_end(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        if trainer.sanity_checking or trainer.fast_dev_run or self._batch is None:
            return
        if trainer.current_epoch % self.every_n_epochs:
            return
        batch, self._batch = self._batch, None
        with torch.no_grad():
            predicted = pl_module(batch["image"].to(pl_module.device)).cpu().numpy()
        target = batch["target"].cpu().numpy()
        metric = pl_module.hparams.metric
        nside = nside_for_num_anchors(target.shape[1])
        folder = Path(trainer.log_dir or trainer.default_root_dir) / "umaps" / f"epoch={trainer.current_epoch:03d}"
        folder.mkdir(parents=True, exist_ok=True)
        images = {}
        for index in range(min(self.num_samples, len(target))):
            directions = view_anchors(batch["pose"][index, :3, 3].cpu().numpy(), nside)
            figure = umap_comparison_figure(directions, predicted[index], target[index], metric, batch["key"][index])
            images[f"val/umap_{index}"] = save_figure(figure, folder / f"{batch['key'][index]}.png", dpi=90)
        r = float(np.corrcoef(predicted.reshape(-1), target.reshape(-1))[0, 1])
        figure = new_figure(figsize=(3.6, 3.6))
        axes = figure.subplots()
        axes.scatter(target.reshape(-1), predicted.reshape(-1), s=3, alpha=0.4)
        low, high = float(target.min()), float(target.max())
        axes.plot([low, high], [low, high], "k--", linewidth=1)
        axes.set_xlabel(f"true {metric}")
        axes.set_ylabel(f"predicted {metric}")
        axes.set_title(f"epoch {trainer.current_epoch}: Pearson r = {r:.3f}", fontsize=9)
        figure.tight_layout()
        images["val/scatter"] = save_figure(figure, folder / "scatter.png", dpi=90)
        for logger in trainer.loggers:
            if isinstance(logger, WandbLogger):
                logger.log_image(key="val/umaps", images=[str(p) for p in images.values()], step=trainer.global_step)
