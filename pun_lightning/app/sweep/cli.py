"""``python -m pun_lightning sweep {run,status,table} --config FILE [--set KEY=VALUE ...]``.

``run`` runs every unfinished job and then writes the table; ``status`` counts finished jobs;
``table`` writes ``table.{md,csv,png}`` from the finished cells. ``--set executor='{name: local,
workers: 2}'`` (YAML values) changes one key of the sweep config for this call.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m pun_lightning sweep", description=__doc__.splitlines()[0])
    parser.add_argument("action", choices=("run", "status", "table"))
    parser.add_argument("--config", required=True, help="a sweep config (configs/sweeps/*.yaml)")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override one top-level key of the sweep config (YAML value)",
    )
    return parser


def main(args: Sequence[str] | None = None) -> int:
    options = _parser().parse_args(list(args) if args is not None else None)
    # The sweep stack (torch, Lightning through the fits) loads after parsing: --help costs no import.
    import yaml

    from pun_lightning.app.sweep.config import SweepError, load_sweep_config
    from pun_lightning.app.sweep.runner import FAILURES, plan, run, status
    from pun_lightning.app.sweep.table import write_table

    overrides = {}
    for item in options.set:
        key, sep, value = item.partition("=")
        if not sep:
            raise SystemExit(f"sweep: --set {item!r}: expected KEY=VALUE")
        try:
            overrides[key] = yaml.safe_load(value)
        except yaml.YAMLError as error:
            problem = getattr(error, "problem", None) or str(error).splitlines()[0]
            raise SystemExit(f"sweep: --set {item!r}: the value is not YAML ({problem})") from None
    try:
        config = load_sweep_config(options.config, **overrides)
        if options.action == "status":
            work = plan(config)
            tasks = {"data": work.datasets, "models": work.models, "cells": work.evaluations}
            for kind, (done, total) in status(config).items():
                failed = sum(work.error(kind, name) is not None and not work.done(kind, name) for name in tasks[kind])
                print(f"{kind}: {done} / {total} finished" + (f", {failed} failed (error.json)" if failed else ""))
            return 0
        if options.action == "table":
            try:
                print(write_table(config).read_text())
            except FileNotFoundError as error:  # no cell has finished yet: said in one line
                raise SystemExit(f"sweep: {error}") from None
            return 0
        result = run(config)
        if any(status(config)[kind][0] for kind in ("cells", "models")):
            print(write_table(config).read_text())
    except SweepError as error:  # a refused config, or a folder another run holds: one line, no traceback
        raise SystemExit(str(error)) from None
    if result["failures"]:
        print(f"sweep: {len(result['failures'])} jobs failed ({config.out_dir}/{FAILURES}); a rerun runs them again",
              file=sys.stderr)  # fmt: skip
        return 1
    return 0
