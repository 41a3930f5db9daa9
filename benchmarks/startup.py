"""Start-up time of each command, beside ``import torch`` and ``import lightning``, in one run.

    python benchmarks/startup.py [--repeats 3]

Each figure is the best of ``--repeats`` fresh interpreters (wall-clock seconds, the file cache warm
after the first). Targets (issue 30): ``python -m data_gen --help`` under 3 s; ``fit --help`` at most
``import lightning`` plus 1 s; the commands that never train do not import Lightning, timm or W&B.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time

PYTHON = sys.executable
CASES = {
    "import torch": [PYTHON, "-c", "import torch"],
    "import lightning (LightningCLI)": [PYTHON, "-c", "import lightning.pytorch.cli"],
    "python -m data_gen --help": [PYTHON, "-m", "data_gen", "--help"],
    "python -m data_gen generate --help": [PYTHON, "-m", "data_gen", "generate", "--help"],
    "python -m pun_lightning --help": [PYTHON, "-m", "pun_lightning", "--help"],
    "python -m pun_lightning fit --help": [PYTHON, "-m", "pun_lightning", "fit", "--help"],
    "python -m pun_lightning evaluate --help": [PYTHON, "-m", "pun_lightning", "evaluate", "--help"],
    "python -m pun_lightning select --help": [PYTHON, "-m", "pun_lightning", "select", "--help"],
    "python -m pun_lightning sweep --help": [PYTHON, "-m", "pun_lightning", "sweep", "--help"],
    "python -m pun_lightning next-view --help": [PYTHON, "-m", "pun_lightning", "next-view", "--help"],
}
#: what a command must not import (checked in the same run, with ``-X importtime``)
HEAVY = ("lightning", "timm", "wandb")


def _seconds(command: list[str], repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        subprocess.run(command, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        best = min(best, time.perf_counter() - start)
    return best


def _heavy_imports(command: list[str]) -> list[str]:
    """The packages of ``HEAVY`` that ``command`` imports (from ``-X importtime``'s report)."""
    result = subprocess.run([command[0], "-X", "importtime", *command[1:]], check=True, capture_output=True, text=True)
    loaded = {line.rsplit("|", 1)[-1].strip().split(".")[0] for line in result.stderr.splitlines() if "|" in line}
    return [name for name in HEAVY if name in loaded]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    times = {name: _seconds(command, args.repeats) for name, command in CASES.items()}
    torch_s, lightning_s = times["import torch"], times["import lightning (LightningCLI)"]
    width = max(map(len, CASES))
    for name, seconds in times.items():
        heavy = ", ".join(_heavy_imports(CASES[name])) if name.startswith("python") else ""
        print(
            f"{name:<{width}}  {seconds:6.2f} s  ({seconds / torch_s:4.2f}× torch, {seconds - lightning_s:+6.2f} s "
            f"against lightning){'  imports: ' + heavy if heavy else ''}"
        )


if __name__ == "__main__":
    main()
