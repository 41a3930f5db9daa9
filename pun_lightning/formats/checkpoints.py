"""Reading ``torch.save`` files (``fit`` checkpoints, backbone and LPIPS weights) without running code.

A ``.ckpt`` is a pickle, and a pickle can call any function while it loads. Every loader of this
project reads through ``load_torch_file``: ``torch.load(weights_only=True)``, whose unpickler builds
only tensors, storages, containers and plain values, plus the globals of ``ALLOWED_GLOBALS``. A file
that names any other global is refused before that global is looked up, with a message naming the
file and the global. Lightning's own loader (``fit|validate|test|predict --ckpt_path``) is held to
the same rule in ``pun_lightning.app.train``.

The checkpoints ``fit`` writes hold only such data (``UPNet`` and ``NUMDataModule`` save plain
hyperparameters; the callbacks' states are numbers, strings and tensors), so nothing is allowed
beyond torch's defaults. A type a future checkpoint needs goes into ``ALLOWED_GLOBALS``: a class
whose construction runs no code of the file's choosing.
"""

from __future__ import annotations

import os
import pickle
import re
from pathlib import Path
from typing import Any

import torch

#: Globals a checkpoint may name beyond torch's weights-only defaults (none today; see above).
ALLOWED_GLOBALS: tuple[Any, ...] = ()


class CheckpointError(ValueError):
    """A file that is not a readable checkpoint, or that would run code when loaded."""


def _unpickler_detail(error: BaseException) -> tuple[str | None, str]:
    """(the global torch's weights-only unpickler refused, or None; its one-line reason), from its long message."""
    text = str(error)
    # torch's two wordings: "Unsupported global: GLOBAL x.y" and "unsupported GLOBAL x.y whose module x is blocked"
    found = re.search(r"Unsupported global: GLOBAL ([\w.]+)", text) or re.search(
        r"unsupported GLOBAL ([\w.]+) whose module [\w.]+ is blocked", text
    )
    if found:
        return found.group(1), found.group(0)
    detail = text.split("WeightsUnpickler error:", 1)[-1]
    return None, next((line.strip() for line in detail.splitlines() if line.strip()), text.splitlines()[0])


def load_torch_file(path: str | Path, option: str = "--ckpt") -> Any:
    """The contents of a ``torch.save`` file, loaded on the CPU without running code from it.

    ``option`` names where the path came from (``--ckpt``, ``model.pretrained_path``) in the messages:
    ``FileNotFoundError`` when there is no file, ``CheckpointError`` when it is not a torch file or
    names a global outside torch's defaults and ``ALLOWED_GLOBALS``."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{option} {path} does not exist")
    try:
        with torch.serialization.safe_globals(list(ALLOWED_GLOBALS)):
            return torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as error:
        refused, detail = _unpickler_detail(error)
        if refused is not None:
            raise CheckpointError(
                f"{option} {path}: refused: it names {refused}, which is not a tensor or plain data, and loading "
                "it could run code (pun-lightning loads checkpoints with weights_only=True); re-save it from a "
                "trusted session as plain data (torch.save of the state dict and hyperparameters)"
            ) from None
        raise CheckpointError(f"{option} {path}: not a readable checkpoint ({detail})") from None
    except Exception as error:  # torch raises many types for a file that is not a torch file, or is cut short
        raise CheckpointError(f"{option} {path}: not a readable checkpoint ({type(error).__name__}: {error})") from None


def read_checkpoint(path: str | Path, option: str = "--ckpt") -> dict[str, Any]:
    """A Lightning ``fit`` checkpoint (``load_torch_file``), checked to hold a ``state_dict``."""
    checkpoint = load_torch_file(path, option)
    if not isinstance(checkpoint, dict) or "state_dict" not in checkpoint:
        raise CheckpointError(f"{option} {path}: not a Lightning checkpoint (no state_dict); use a `fit` checkpoint")
    return checkpoint


#: What ``export_weights`` keeps of a ``fit`` checkpoint: the weights and what loading them as a model
#: reads (``UPNet``'s and ``NUMDataModule``'s hyperparameters), with the epoch and step it was written at.
WEIGHTS_KEYS = (
    "epoch",
    "global_step",
    "pytorch-lightning_version",
    "state_dict",
    "hparams_name",
    "hyper_parameters",
    "datamodule_hparams_name",
    "datamodule_hyper_parameters",
)


def export_weights(path: str | Path, out: str | Path) -> Path:
    """Write the model of the ``fit`` checkpoint ``path`` alone to ``out`` (``WEIGHTS_KEYS``): a third of
    its size, without the optimizer's moments, the schedulers', loops' and callbacks' states and the
    logger's run. ``select``, ``evaluate``, ``test`` and ``next-view`` read it as they read the whole
    checkpoint, and predict the same to the bit; ``fit --ckpt_path`` cannot resume training from it.
    It is how a result's model is kept with the result (studies/verdict/README.md, "The verdict's model"). Written
    through a temporary file and a rename: never half a file."""
    checkpoint = read_checkpoint(path)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp")
    torch.save({key: checkpoint[key] for key in WEIGHTS_KEYS if key in checkpoint}, tmp)
    os.replace(tmp, out)
    return out


def main(args: list[str] | None = None) -> int:
    """``python -m pun_lightning.formats.checkpoints export CKPT OUT``: ``export_weights``."""
    import argparse

    parser = argparse.ArgumentParser(prog="python -m pun_lightning.formats.checkpoints")
    commands = parser.add_subparsers(dest="command", required=True)
    export = commands.add_parser("export", help="write the model of a fit checkpoint alone (export_weights)")
    export.add_argument("ckpt", type=Path, help="a fit checkpoint (read without running code)")
    export.add_argument("out", type=Path, help="the file to write")
    parsed = parser.parse_args(args)
    try:
        out = export_weights(parsed.ckpt, parsed.out)
    except (CheckpointError, FileNotFoundError) as error:
        raise SystemExit(f"export: {error}") from None
    print(f"{out}: the weights of {parsed.ckpt} ({out.stat().st_size / 2**20:.1f} MiB)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
