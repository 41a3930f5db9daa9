"""The means over objects of a ``benchmarks/instrument.py`` table, per instrument, and the issue's bars.

    python studies/instrument/means.py studies/instrument/results/both_grids.md

Reads the rows the benchmark printed (``| object | instrument | ... |``; a run stopped part-way has no
mean rows of its own) and prints, for the objects every instrument has, the mean of each column per
instrument, then the new instrument's bars. Nothing is recomputed from fits: these are the printed
values, averaged.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np


def read_rows(path: Path) -> tuple[list[str], dict[str, dict[str, dict[str, float]]]]:
    """The columns and ``{instrument: {object: {column: value}}}`` of the table's object rows."""
    columns: list[str] = []
    rows: dict[str, dict[str, dict[str, float]]] = {}
    for line in path.read_text().splitlines():
        cells = [cell.strip() for cell in line.strip().strip("|").split("|")]
        if cells[:2] == ["object", "instrument"]:
            columns = cells[2:]
        elif columns and len(cells) == len(columns) + 2 and cells[0] not in ("mean", "") and "---" not in cells[0]:
            rows.setdefault(cells[1], {})[cells[0]] = dict(zip(columns, map(float, cells[2:]), strict=True))
    return columns, rows


def main(path: str) -> None:
    columns, rows = read_rows(Path(path))
    common = sorted(set.intersection(*(set(found) for found in rows.values())))
    print(f"{len(common)} objects under every instrument: {', '.join(common)}\n")
    print("| instrument | " + " | ".join(columns) + " |")
    print("|---|" + "---:|" * len(columns))
    means = {}
    for name, found in rows.items():
        means[name] = {column: float(np.mean([found[obj][column] for obj in common])) for column in columns}
        print(f"| {name} | " + " | ".join(f"{means[name][column]:.2f}" for column in columns) + " |")
    if {"old", "new"} <= set(means):
        old, new = means["old"], means["new"]
        lowest = min(rows["new"][obj]["train"] for obj in common)
        noise = max(new["field_seeds"], new["render_seed"])
        print(f"\nnew: training poses {new['train']:.2f} dB (lowest object {lowest:.2f}; bar 35); all-eval - uniform "
              f"{new['all_eval_minus_uniform']:+.2f} dB at the 40 poses, {new['all_eval_minus_uniform_holdout']:+.2f} "
              f"at the held-out grid (bar 3); noise {noise:.2f} against half the rotations' spread "
              f"{new['rotations'] / 2:.2f}; fit {new['fit_s'] / old['fit_s']:.2f}x the old wall time, "
              f"{new['fit_cpu_s'] / old['fit_cpu_s']:.2f}x its CPU time (bar 3)")  # fmt: skip


if __name__ == "__main__":
    main(sys.argv[1])
