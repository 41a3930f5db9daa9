"""UPNet training: ``NUMDataModule`` (WebDataset shards → batches) and ``UPNet`` (the LightningModule).

Reads datasets in the format of ``pun_lightning.formats.shards``; never imports ``data_gen`` (the
generation that ``fit`` triggers on a fresh clone is wired in ``pun_lightning.app.train``).
"""

from pun_lightning.training.datamodule import NUMDataModule
from pun_lightning.training.upnet import UPNet

__all__ = ["NUMDataModule", "UPNet"]
