"""``python -m pun_lightning {fit,validate,test,predict} --config FILE ...``: UPNet training.

A ``LightningCLI`` over ``UPNet`` and ``GeneratingNUMDataModule``: every init argument is a config
key (``--help`` lists them, ``--print_config`` prints the resolved config, several ``--config``
files layer left to right). ``model.backbone`` also picks the data transform (linked to
``data.backbone``) and ``data.metric`` is passed to ``model.metric``.

``GeneratingNUMDataModule`` is the training ``NUMDataModule`` plus the one thing that needs
``data_gen``: with ``generate_config`` set, ``prepare_data`` generates the dataset when ``root`` has
no manifest yet, so the quickstart works from a fresh clone.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

import yaml
from lightning.pytorch.cli import LightningCLI

from data_gen.config import config_from_dict
from data_gen.generate import generate
from pun_lightning.app.resume import resolve_last
from pun_lightning.formats.shards import MANIFEST_FILE, DatasetError
from pun_lightning.training import NUMDataModule, UPNet


class GeneratingNUMDataModule(NUMDataModule):
    """``NUMDataModule`` that makes its dataset first when there is none.

    Args:
        generate_config: a data_gen config (``configs/data/*.yaml``) that ``prepare_data`` runs when
            ``root`` has no manifest (``out_dir`` becomes ``root``); None: never generate.
        generate_workers: processes for that generation (one Blender each).
        **kwargs: the ``NUMDataModule`` arguments.
    """

    def __init__(self, *args, generate_config: str | None = None, generate_workers: int = 2, **kwargs):
        super().__init__(*args, **kwargs)
        self.save_hyperparameters()

    def prepare_data(self) -> None:
        if (self.root / MANIFEST_FILE).is_file() or self.hparams.generate_config is None:
            return
        if self.trainer is not None and self.trainer.state.fn == "predict" and self.predicts_from_images():
            return  # predicting a folder of images needs no dataset
        path = Path(self.hparams.generate_config)
        if not path.is_file():
            raise DatasetError(f"data.generate_config: {path} does not exist")
        config = config_from_dict({**yaml.safe_load(path.read_text()), "out_dir": str(self.root)})
        print(f"{self.root}: no dataset yet; generating it from {path} (python -m data_gen generate)")
        generate(config, workers=self.hparams.generate_workers)


class PUNCLI(LightningCLI):
    def add_arguments_to_parser(self, parser) -> None:
        parser.link_arguments("model.backbone", "data.backbone")
        parser.link_arguments("data.metric", "model.metric")

    def before_instantiate_classes(self) -> None:
        """``fit --ckpt_path last`` continues the latest run of this root (``pun_lightning.app.resume``)."""
        if self.subcommand == "fit" and self.config.fit.ckpt_path == "last":
            print(resolve_last(self.config.fit))


def main(args: Sequence[str] | None = None, run: bool = True) -> PUNCLI:
    """Run the CLI (``args`` as on the command line; None reads ``sys.argv``; ``run=False`` only
    instantiates model, data and trainer, for tests).

    With ``args``, ``sys.argv`` is set aside while the CLI runs: a caller's own command line (``sweep
    run --config ...``, whose fits call this) is not this CLI's, and LightningCLI warns on every call
    when it sees both."""
    saved = sys.argv
    if args is not None:
        sys.argv = sys.argv[:1]
    try:
        return PUNCLI(
            UPNet,
            GeneratingNUMDataModule,
            seed_everything_default=0,
            save_config_kwargs={"overwrite": True},
            args=list(args) if args is not None else None,
            run=run,
        )
    finally:
        sys.argv = saved
