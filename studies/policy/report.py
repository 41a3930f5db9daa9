"""The policy study's table: each method at each budget, and its difference to the better coverage baseline.

    python studies/policy/report.py runs/avs/quickstart_val_cap_lattice [--against uniform-budget farthest]

Reads an evaluate run's ``scores.csv`` and prints, for every number of views and every score column
asked (``psnr`` at the 40 reference poses, ``psnr_holdout`` at the held-out grid), each method's mean
over objects of its mean over seeds, and each method minus the better of the ``--against`` methods
at that budget (the one with the higher mean), with the 95 % bootstrap interval over objects and the
objects it wins (``pun_lightning.avs.statistics.object_difference``). Only the objects every method ran
with every seed count (a run reported part-way, ``--scored_only true``, has others).
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np

from pun_lightning.avs.statistics import object_difference, per_object


def read_scores(run: Path) -> list[dict]:
    with open(run / "scores.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    for row in rows:
        row["views"], row["seed"] = int(row["views"]), int(row["seed"])
        for key, value in list(row.items()):
            if key not in ("object", "method", "views", "seed"):
                row[key] = float(value) if value not in ("", None) else float("nan")
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path)
    parser.add_argument("--against", nargs="*", default=["uniform-budget", "farthest"])
    parser.add_argument("--columns", nargs="*", default=["psnr", "psnr_holdout"])
    options = parser.parse_args()
    rows = read_scores(options.run)
    methods = list(dict.fromkeys(row["method"] for row in rows))
    seeds = sorted({row["seed"] for row in rows})
    # only the objects that every method ran with every seed (a run reported part-way has others)
    done = {(row["object"], row["method"], row["seed"]) for row in rows}
    objects = sorted(name for name in {row["object"] for row in rows}
                     if all((name, m, s) in done for m in methods for s in seeds))  # fmt: skip
    rows = [row for row in rows if row["object"] in objects]
    print(f"{options.run}: {len(objects)} objects ({', '.join(objects)}), seeds {seeds}\n")
    for column in options.columns:
        if not any(np.isfinite(row.get(column, np.nan)) for row in rows):
            continue
        for views in sorted({row["views"] for row in rows}):
            means = {m: per_object(rows, m, views, column) for m in methods}
            baselines = [m for m in options.against if means.get(m)]
            better = max(baselines, key=lambda m: np.mean(list(means[m].values()))) if baselines else None
            print(f"{column} at {views} views (the better baseline: {better})\n")
            print(f"| method | mean | − {better} [95 % CI], objects won |")
            print("|---|---:|---|")
            for method in methods:
                if not means[method]:
                    continue
                difference = object_difference(means[method], means[better]) if better and method != better else ""
                print(f"| {method} | {np.mean(list(means[method].values())):.2f} | {difference} |")
            print()


if __name__ == "__main__":
    main()
