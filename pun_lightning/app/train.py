"""``python -m pun_lightning {fit,validate,test,predict} --config FILE ...``: UPNet training.

A ``LightningCLI`` over ``UPNet`` and ``GeneratingNUMDataModule``: every init argument is a config
key (``--help`` lists them, ``--print_config`` prints the resolved config, several ``--config``
files layer left to right). ``model.backbone`` also picks the data transform (linked to
``data.backbone``); ``data.metric``, ``data.nside`` and ``data.image_size`` set ``model.metric``,
``model.num_anchors`` (12·nside²) and ``model.image_size`` (links: those model keys are not set in
configs).

``GeneratingNUMDataModule`` is the training ``NUMDataModule`` plus the one thing that needs
``data_gen``: with ``generate_config`` set, ``prepare_data`` generates the dataset when ``root`` has
no manifest yet, so the quickstart works from a fresh clone.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

import torch
import yaml
from lightning.pytorch.cli import LightningCLI

from data_gen.config import config_from_dict
from pun_lightning.app.config_files import check_command_line
from pun_lightning.app.resume import resolve_last
from pun_lightning.devices import require_accelerator
from pun_lightning.formats.checkpoints import CheckpointError, read_checkpoint
from pun_lightning.formats.shards import MANIFEST_FILE, DatasetError
from pun_lightning.geometry import num_anchors
from pun_lightning.settings import ConfigFileError, refusal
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
        from data_gen.generate import generate  # Blender and the labels: only when data must be made

        generate(config, workers=self.hparams.generate_workers)


#: ``--ckpt_path`` keywords that Lightning resolves itself (``last`` is resolved here first, ``resume``).
SPECIAL_CKPT_PATHS = ("last", "best", "hpc", "registry")


def hpc_checkpoint(config) -> Path | None:
    """The checkpoint Lightning resumes as ``hpc``: the highest ``hpc_ckpt_<n>.ckpt`` of
    ``trainer.default_root_dir``, when ``--ckpt_path hpc`` asks for it or, in a Slurm job (Lightning's
    ``SLURMEnvironment.detect``), when there is no ``--ckpt_path`` (a requeued job resumes so by itself).
    None otherwise. It is read and checked like any ``--ckpt_path`` file (Lightning's own path skipped
    the metric, nside and size check: an MSE checkpoint resumed a PSNR fit)."""
    from lightning.fabric.plugins.environments import SLURMEnvironment

    asked = config.get("ckpt_path")
    if asked != "hpc" and not (asked is None and config.get("trainer") is not None and SLURMEnvironment.detect()):
        return None
    root = Path(config.trainer.get("default_root_dir") or ".")
    versions = [(int(path.stem.removeprefix("hpc_ckpt_")), path) for path in root.glob("hpc_ckpt_*.ckpt")
                if path.stem.removeprefix("hpc_ckpt_").isdigit()]  # fmt: skip
    return max(versions)[1] if versions else None


def check_checkpoint(config, path: str, checkpoint: dict[str, Any]) -> None:
    """Refuse a checkpoint made for another metric, nside or image size than the config's data.

    Lightning replaces the config's ``model`` by the checkpoint's hyperparameters but keeps its
    ``data``: a PSNR checkpoint resumed on an MSE config kept the PSNR target statistics under the
    MSE label, and exited 0."""
    model = checkpoint.get("hyper_parameters") or {}
    data = checkpoint.get("datamodule_hyper_parameters") or {}
    saved = {"metric": model.get("metric", data.get("metric")), "nside": data.get("nside"),
             "image_size": data.get("image_size")}  # fmt: skip
    for key, value in saved.items():
        wanted = config.data.get(key)
        if value is not None and wanted is not None and value != wanted:
            raise CheckpointError(f"--ckpt_path {path}: made with data.{key} {value!r}, the config has "
                                  f"data.{key} {wanted!r}; use a checkpoint of this config, or set "
                                  f"--data.{key} {value}")  # fmt: skip


class PUNCLI(LightningCLI):
    def add_arguments_to_parser(self, parser) -> None:
        """One fact, one key: the data's metric, nside and image size set the model's metric, anchor count
        and input size; the model's backbone sets the data transform."""
        parser.link_arguments("model.backbone", "data.backbone")
        parser.link_arguments("data.metric", "model.metric")
        parser.link_arguments("data.nside", "model.num_anchors", compute_fn=num_anchors)
        parser.link_arguments("data.image_size", "model.image_size")
        parser.add_argument("--float32_matmul_precision", type=Literal["highest", "high", "medium"] | None,
                            default=None, help="torch.set_float32_matmul_precision before the fit: 'high' "
                            "runs float32 matmuls as TF32 on an Ampere or later GPU (null: torch's "
                            "default, 'highest', full FP32)")  # fmt: skip

    def parse_arguments(self, parser, args) -> None:
        """Parse, then read a ``--ckpt_path`` file without running code and check it against the config,
        before Lightning reads its hyperparameters; ``fit --ckpt_path last`` continues the latest run of
        this root (``pun_lightning.app.resume``). Loading is weights-only: ``--weights_only false`` is
        refused (``pun_lightning.formats.checkpoints``). A GPU the trainer asks for is there, or the run
        stops in one line (``pun_lightning.devices``)."""
        super().parse_arguments(parser, args)
        subcommand = self.config.get("subcommand")
        config = self.config[subcommand] if subcommand else self.config
        require_accelerator(config.trainer.get("accelerator"))  # before the seed's log line: one line only
        if subcommand is None:
            return
        if config.get("weights_only") is False:
            raise CheckpointError("--weights_only false: refused; checkpoints are loaded as tensors "
                                  "and plain data only, so that no file can run code")  # fmt: skip
        if "weights_only" in config:
            config.weights_only = True
        checkpoint, path = None, config.get("ckpt_path")
        hpc = hpc_checkpoint(config)
        if subcommand == "fit" and path == "last":
            line, checkpoint = resolve_last(config)
            path = config.ckpt_path
            print(line)
        elif path == "hpc" and hpc is None:  # Lightning refused it only after writing config.yaml
            root = config.trainer.get("default_root_dir") or "."
            raise CheckpointError(f"--ckpt_path hpc: no hpc_ckpt_<n>.ckpt in {root} (trainer.default_root_dir) "
                                  "to resume")  # fmt: skip
        elif hpc is not None:  # `hpc`, or Lightning's own resume of a requeued Slurm job (no --ckpt_path)
            checkpoint, path = read_checkpoint(hpc, "--ckpt_path hpc:"), str(hpc)
            self._resumes_hpc = True
        elif path not in (None, *SPECIAL_CKPT_PATHS):
            checkpoint = read_checkpoint(path, "--ckpt_path")
        if checkpoint is not None:
            check_checkpoint(config, path, checkpoint)

    def before_instantiate_classes(self) -> None:
        """Before anything is built: the matmul precision is set, and a model whose weights come from a
        ``--ckpt_path`` is built without its pretrained ones (no download, no pretrained file needed:
        ``UPNet.PRETRAINING_KEYS``). (A GPU the trainer asks for was checked when the arguments were
        parsed: ``pun_lightning.devices.require_accelerator``.)"""
        subcommand = self.config.get("subcommand")
        config = self.config[subcommand] if subcommand else self.config
        if config.get("float32_matmul_precision") is not None:
            torch.set_float32_matmul_precision(config.float32_matmul_precision)
        if config.get("ckpt_path") is not None or getattr(self, "_resumes_hpc", False):
            for key in UPNet.PRETRAINING_KEYS:
                config.model[key] = False if key == "pretrained" else None


def main(args: Sequence[str] | None = None, run: bool = True) -> PUNCLI:
    """Run the CLI (``args`` as on the command line; None reads ``sys.argv``; ``run=False`` only
    instantiates model, data and trainer, for tests).

    With ``args``, ``sys.argv`` is set aside while the CLI runs: a caller's own command line (``sweep
    run --config ...``, whose fits call this) is not this CLI's, and LightningCLI warns on every call
    when it sees both."""
    try:
        check_command_line(list(sys.argv[1:] if args is None else args))
    except ConfigFileError as error:
        raise refusal(next(iter(args or sys.argv[1:]), "fit"), error) from None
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
