"""The verdict's report from whatever the protocol run has finished: tables and curves with bands.

    python benchmarks/verdict.py [--run runs/avs/quickstart_verdict] [--out docs/images/verdict_curves.png]

Reads each suite's ``scores.csv`` of ``configs/avs/quickstart_verdict.yaml``'s run (a run cut short
writes them only at its end; the cells of an unfinished one are in ``<suite>/cells/``, which this reads
too), prints ``pun_lightning.app.reports.verdict_md`` per suite (the paper's Table 1 layout, PUN's
paired differences with bootstrap intervals over objects, the rotations' headroom) and draws PSNR
against the number of views per method with a 95 % bootstrap band over objects.
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import numpy as np
import yaml

from pun_lightning.app.reports import verdict_md
from pun_lightning.avs.statistics import per_object
from pun_lightning.plots import new_figure, save_figure

CURVES = (
    "pun",
    "pun-polar",
    "pun-oracle",
    "uniform",
    "uniform-budget",
    "farthest",
    "random",
    "random-ref",
    "tammes-ref",
    "fibonacci-ref",
)


def read_rows(suite: Path) -> list[dict]:
    """The suite's rows: from its cells (every finished one), else its scores.csv."""
    rows = []
    for path in sorted((suite / "cells").glob("*.json")):
        record = json.loads(path.read_text())
        timing = record["timing"]
        method = record["method"]
        for k, values in record["scores"].items():
            rows.append(
                {"object": timing["object"], "method": method, "seed": timing["seed"], "views": int(k), **values}
            )
    if rows or not (suite / "scores.csv").is_file():
        return rows
    with open(suite / "scores.csv") as handle:
        for row in csv.DictReader(handle):
            rows.append(
                {
                    key: (value if key in ("object", "method") else float(value) if value else np.nan)
                    for key, value in row.items()
                }
                | {"views": int(row["views"]), "seed": int(row["seed"])}
            )
    return rows


def band(values: np.ndarray, resamples: int = 2000) -> tuple[float, float]:
    draws = np.random.default_rng(0).integers(0, len(values), (resamples, len(values)))
    return tuple(np.percentile(values[draws].mean(axis=1), [2.5, 97.5]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", type=Path, default=Path("runs/avs/quickstart_verdict"))
    parser.add_argument("--out", type=Path, default=Path("docs/images/verdict_curves.png"))
    parser.add_argument(
        "--config",
        type=Path,
        default=Path("configs/avs/quickstart_verdict.yaml"),
        help="the run's config (its methods give the order of the rows)",
    )
    options = parser.parse_args()
    order = yaml.safe_load(options.config.read_text())["methods"] if options.config.is_file() else None
    suites = sorted(
        path for path in options.run.iterdir() if (path / "cells").is_dir() or (path / "scores.csv").is_file()
    )
    figure = new_figure(figsize=(5.2 * len(suites), 3.8))
    for column, suite in enumerate(suites):
        rows = read_rows(suite)
        print(f"## {suite.name}: {len({r['object'] for r in rows})} objects\n\n{verdict_md(rows, order=order)}\n")
        axes = figure.add_subplot(1, len(suites), column + 1)
        for method in CURVES:
            ks = sorted({r["views"] for r in rows if r["method"] == method})
            if not ks:
                continue
            means, lows, highs = [], [], []
            for k in ks:
                values = np.array(list(per_object(rows, method, k).values()))
                means.append(values.mean())
                low, high = band(values)
                lows.append(low)
                highs.append(high)
            style = "--" if method.endswith("-ref") else "-"
            (line,) = axes.plot(ks, means, style, marker="o", markersize=3, label=method)
            axes.fill_between(ks, lows, highs, color=line.get_color(), alpha=0.12)
        upper = per_object(rows, "all-eval", 40)
        if upper:
            axes.axhline(np.mean(list(upper.values())), color="grey", linestyle=":", label="all-eval (40 views)")
        objects = len({r["object"] for r in rows})
        axes.set_title(f"{suite.name}: {objects} objects (band: 95 % over objects)", fontsize=9)
        axes.set_xlabel("number of views")
        axes.set_ylabel("PSNR (dB)")
        axes.grid(alpha=0.3)
        axes.legend(fontsize=6)
    figure.tight_layout()
    print("written:", save_figure(figure, options.out, dpi=120))


if __name__ == "__main__":
    main()
