"""Command line: ``python -m pun_lightning {fit,validate,test,predict} --config FILE ...``.

A ``LightningCLI`` over ``UPNet`` and ``NUMDataModule``: every init argument is a config key
(``--help`` lists them, ``--print_config`` prints the resolved config, several ``--config`` files
layer left to right). ``model.backbone`` also picks the data transform (linked to
``data.backbone``) and ``data.metric`` is passed to ``model.metric``.
"""

from __future__ import annotations

from collections.abc import Sequence

from lightning.pytorch.cli import LightningCLI

from pun_lightning.datamodule import NUMDataModule
from pun_lightning.upnet import UPNet


class PUNCLI(LightningCLI):
    def add_arguments_to_parser(self, parser) -> None:
        parser.link_arguments("model.backbone", "data.backbone")
        parser.link_arguments("data.metric", "model.metric")


def main(args: Sequence[str] | None = None, run: bool = True) -> PUNCLI:
    """Run the CLI (``args`` as on the command line; None reads ``sys.argv``; ``run=False`` only
    instantiates model, data and trainer, for tests)."""
    return PUNCLI(
        UPNet,
        NUMDataModule,
        seed_everything_default=0,
        save_config_kwargs={"overwrite": True},
        args=list(args) if args is not None else None,
        run=run,
    )
