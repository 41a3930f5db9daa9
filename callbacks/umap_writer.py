"""``UMapWriter``: write the UMaps that ``predict`` produces to ``<output_dir>/umaps.npz``.

The file holds ``keys`` (sample keys or image file stems) and ``umaps`` (N, K) float32 in raw metric
units, plus ``metric``. Under DDP each rank writes ``umaps.rank<r>.npz``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from lightning.pytorch.callbacks import BasePredictionWriter
from typing_extensions import override


class UMapWriter(BasePredictionWriter):
    """Args:
    output_dir: folder of the npz file.
    """

    def __init__(self, output_dir: str):
        super().__init__(write_interval="epoch")
        self.output_dir = Path(output_dir)

    @override
    def write_on_epoch_end(self, trainer, pl_module, predictions, batch_indices) -> None:
        self.output_dir.mkdir(parents=True, exist_ok=True)
        batches = predictions[0] if predictions and isinstance(predictions[0], list) else predictions
        keys = [key for batch in batches for key in batch["key"]]
        umaps = torch.cat([batch["umap"] for batch in batches]).float().cpu().numpy()
        name = "umaps.npz" if trainer.world_size == 1 else f"umaps.rank{trainer.global_rank}.npz"
        np.savez(self.output_dir / name, keys=np.array(keys), umaps=umaps, metric=pl_module.hparams.metric)
