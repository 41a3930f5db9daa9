"""``python -m pun_lightning``: ``fit|validate|test|predict`` (UPNet training, ``pun_lightning.app.train``),
``select|evaluate`` (active view selection, ``pun_lightning.app.avs_cli``) , ``sweep``
(ablation grids, ``pun_lightning.app.sweep``) and ``next-view`` (your own camera, ``pun_lightning.app.next_view``)."""

from __future__ import annotations

import sys
from collections.abc import Sequence

AVS_COMMANDS = ("select", "evaluate")


def main(args: Sequence[str] | None = None) -> int:
    """Dispatch on the first argument; returns the exit status."""
    first = (sys.argv[1:] if args is None else list(args))[:1]
    if first and first[0] in AVS_COMMANDS:
        from pun_lightning.app.avs_cli import main as avs_main  # the selection stack, loaded only when used

        return avs_main(args)
    if first == ["next-view"]:
        from pun_lightning.app.next_view import main as next_view_main

        return next_view_main((sys.argv[1:] if args is None else list(args))[1:])
    if first == ["sweep"]:
        from pun_lightning.app.sweep.cli import main as sweep_main

        return sweep_main((sys.argv[1:] if args is None else list(args))[1:])
    from pun_lightning.app.train import main as train_main
    from pun_lightning.formats.checkpoints import CheckpointError

    try:
        train_main(args)  # None: LightningCLI reads sys.argv itself
    except CheckpointError as error:  # a refused checkpoint: its message, no traceback
        raise SystemExit(f"{first[0] if first else 'fit'}: {error}") from None
    return 0
