"""evaluate's cells on local worker processes against the same cells in one process, in one run.

    python benchmarks/evaluate_workers.py [--config configs/avs/quickstart_protocol.yaml] [--suite num-inst]
        [--ckpt studies/verdict/upnet.ckpt] [--workers 2] [--methods pun random ...]

Runs one suite of the config twice into fresh folders under ``--out``: first in this process at one
thread (``executor: {name: local, threads: 1}``), then on ``--workers`` worker processes at one thread
each. Prints both wall times and their ratio, and checks that every cell's scores are the same to
the bit (a fit is the same at the same thread count). The suite's banks are rendered first, outside
the timing (evaluate renders the missing ones).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import shutil
import time
from pathlib import Path

import yaml

from pun_lightning.app.evaluate import EvaluateConfig, evaluate, prepare_banks


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", type=Path, default=Path("configs/avs/quickstart_protocol.yaml"))
    parser.add_argument("--suite", default="num-inst")
    parser.add_argument("--ckpt", default="studies/verdict/upnet.ckpt")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--methods", nargs="*", default=None, help="a few of the config's methods (default: all)")
    parser.add_argument("--out", type=Path, default=Path("runs/benchmarks/evaluate_workers"))
    options = parser.parse_args()
    keys = yaml.safe_load(options.config.read_text())
    keys["ckpt"] = options.ckpt
    if options.methods:
        keys["methods"] = options.methods
    config = EvaluateConfig(**keys).suite(options.suite)
    prepare_banks(config, [], progress=False)
    times, cells = {}, {}
    runs = {"serial": {"name": "local", "threads": 1},
            f"{options.workers} workers": {"name": "local", "workers": options.workers, "threads": 1}}  # fmt: skip
    for name, executor in runs.items():
        out = options.out / name.replace(" ", "_")
        shutil.rmtree(out, ignore_errors=True)
        started = time.perf_counter()
        evaluate(dataclasses.replace(config, out_dir=str(out), executor=executor, resume=True), progress=False)
        times[name] = time.perf_counter() - started
        cells[name] = {
            path.name: json.loads(path.read_text())["scores"] for path in sorted((out / "cells").glob("*.json"))
        }
        print(f"{name}: {len(cells[name])} cells in {times[name]:.1f} s", flush=True)
    serial, parallel = runs
    same = cells[serial] == cells[parallel]
    print(f"\n{parallel} / serial: {times[parallel] / times[serial]:.2f}× the time; the same cells to the bit: {same}")
    if not same:
        differ = sorted(name for name in cells[serial] if cells[serial][name] != cells[parallel].get(name))
        print("cells that differ:", ", ".join(differ))


if __name__ == "__main__":
    main()
