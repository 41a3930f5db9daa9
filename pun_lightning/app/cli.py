"""``python -m pun_lightning <command>``: one entry point, eight commands (``COMMANDS``).

The first argument picks the command's module, imported only then: ``--help`` here lists the
commands from this file alone, without torch or Lightning (0.02 s; ``fit --help`` imports the
training stack, several seconds). docs/architecture.md lists what each command's ``--help`` costs.
"""

from __future__ import annotations

import errno
import sys
from collections.abc import Sequence

from pun_lightning.settings import refusal

PROG = "python -m pun_lightning"
#: (command, one line): UPNet training (LightningCLI), selection, sweeps and next-best-view.
COMMANDS = (
    ("fit", "train UPNet (LightningCLI; generates the data of configs/quickstart.yaml on first use)"),
    ("validate", "score a UPNet checkpoint on the val split"),
    ("test", "score a UPNet checkpoint on the test and held-out splits"),
    ("predict", "write UMaps of a split or a folder of images"),
    ("select", "choose views of one object (a view bank or a mesh file) and write the selection log"),
    ("evaluate", "run the active-view-selection benchmark: methods × objects × seeds → tables"),
    ("sweep", "run, count or tabulate an ablation sweep (run | status | table)"),
    ("next-view", "the next camera pose for your own captures (transforms.json)"),
)
TRAINING_COMMANDS = ("fit", "validate", "test", "predict")


def usage() -> str:
    width = max(len(name) for name, _ in COMMANDS)
    lines = [f"usage: {PROG} <command> [options]   ({PROG} <command> --help for its options)", "", "commands:"]
    lines += [f"  {name:<{width}}  {text}" for name, text in COMMANDS]
    return "\n".join(lines)


def no_space(command: str, error: OSError) -> SystemExit:
    """A full disk, as one line naming the file (a bare ``ENOSPC`` named none): what was finished is
    kept (every writer writes a temporary file and renames it), so the same command goes on."""
    where = f" writing {error.filename}" if error.filename else ""
    return SystemExit(f"{command}: no space left on the device{where}; free some space and run the same command "
                      "again: what was finished is kept")  # fmt: skip


def main(args: Sequence[str] | None = None) -> int:
    """Dispatch on the first argument; returns the exit status."""
    argv = sys.argv[1:] if args is None else list(args)
    try:
        return _dispatch(args, argv)
    except OSError as error:
        if error.errno != errno.ENOSPC:
            raise
        raise no_space(argv[0] if argv else PROG, error) from None


def _dispatch(args: Sequence[str] | None, argv: list[str]) -> int:
    first = argv[0] if argv else None
    if first in (None, "-h", "--help"):
        print(usage(), file=sys.stdout if first else sys.stderr)
        return 0 if first else 2
    if first in ("select", "evaluate"):
        from pun_lightning.app.avs_cli import main as avs_main  # the selection stack, loaded only when used

        return avs_main(argv)
    if first == "next-view":
        from pun_lightning.app.next_view import main as next_view_main

        return next_view_main(argv[1:])
    if first == "sweep":
        from pun_lightning.app.sweep.cli import main as sweep_main

        return sweep_main(argv[1:])
    if first not in TRAINING_COMMANDS and not first.startswith("-"):
        print(f"{PROG}: unknown command {first!r}\n\n{usage()}", file=sys.stderr)
        return 2
    from pun_lightning.app.train import main as train_main

    try:
        train_main(args)  # None: LightningCLI reads sys.argv itself
    except ValueError as error:  # bad input (a refused checkpoint, device, dataset, metric, backbone): one line
        raise refusal(first, error) from None
    return 0
