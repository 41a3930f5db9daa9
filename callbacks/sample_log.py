"""``SampleLog``: record which samples each rank trained on, one JSON file per rank and epoch.

For checking data pipelines (distinct samples per rank under DDP, equal batch counts, resumption):
``<dirpath>/rank<r>-epoch<e>.json`` holds ``{"rank", "epoch", "batches", "keys"}``.
"""

from __future__ import annotations

import json
from pathlib import Path

import lightning.pytorch as pl
from typing_extensions import override


class SampleLog(pl.Callback):
    """Args:
    dirpath: folder of the JSON files.
    """

    def __init__(self, dirpath: str):
        self.dirpath = Path(dirpath)
        self._keys: list[str] = []
        self._batches = 0

    @override
    def on_train_epoch_start(self, trainer, pl_module) -> None:
        self._keys, self._batches = [], 0

    @override
    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx) -> None:
        self._keys += list(batch["key"])
        self._batches += 1

    @override
    def on_train_epoch_end(self, trainer, pl_module) -> None:
        self.dirpath.mkdir(parents=True, exist_ok=True)
        record = {
            "rank": trainer.global_rank,
            "epoch": trainer.current_epoch,
            "batches": self._batches,
            "keys": self._keys,
        }
        (self.dirpath / f"rank{trainer.global_rank}-epoch{trainer.current_epoch}.json").write_text(json.dumps(record))
