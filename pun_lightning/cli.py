"""Command line: ``python -m pun_lightning {fit,validate,test,predict} --config FILE ...``.

These subcommands will be a ``LightningCLI`` over the UPNet module and the NUM data module once they
land (issue "UPNet training"). Until then the command exists, checks its config files, and says
plainly that training is not yet available, exiting with status 2: nothing is faked.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import yaml

SUBCOMMANDS = ("fit", "validate", "test", "predict")
NOT_YET_AVAILABLE = 2


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m pun_lightning", description=__doc__.splitlines()[0])
    subcommands = parser.add_subparsers(dest="subcommand", required=True, metavar="{" + ",".join(SUBCOMMANDS) + "}")
    for name in SUBCOMMANDS:
        sub = subcommands.add_parser(name, help=f"{name} UPNet (not yet available)")
        sub.add_argument("--config", action="append", default=[], type=Path, help="YAML config; repeat to layer files")
    return parser


def _check_config(path: Path) -> None:
    if not path.is_file():
        raise SystemExit(f"error: --config {path}: no such file")
    try:
        content = yaml.safe_load(path.read_text())
    except yaml.YAMLError as error:
        raise SystemExit(f"error: --config {path}: not valid YAML ({error})") from error
    if content is not None and not isinstance(content, dict):
        raise SystemExit(f"error: --config {path}: expected a mapping at the top level, got {type(content).__name__}")


def main(args: Sequence[str] | None = None) -> int:
    """Entry point; returns the process exit status."""
    namespace, _unparsed = _parser().parse_known_args(args)
    for path in namespace.config:
        _check_config(path)
    print(
        f"pun_lightning {namespace.subcommand}: not yet available. UPNet training (the data module, the "
        "model and the LightningCLI) lands with the 'UPNet training' issue; the geometry core is ready.",
        file=sys.stderr,
    )
    return NOT_YET_AVAILABLE
