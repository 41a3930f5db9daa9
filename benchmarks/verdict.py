"""The verdict's report from whatever the protocol run has finished: tables and curves with bands.

    python benchmarks/verdict.py [--run runs/avs/quickstart_verdict] [--out docs/images/verdict_curves.png]
        [--pairs docs/images/verdict_pairs.png] [--headroom docs/images/verdict_headroom.png]

Reads each suite's ``scores.csv`` of ``configs/avs/quickstart_verdict.yaml``'s run (a run cut short
writes them only at its end; the cells of an unfinished one are in ``<suite>/cells/``, which this reads
too), prints ``pun_lightning.app.reports.verdict_md`` per suite (the paper's Table 1 layout, PUN's
paired differences with bootstrap intervals over objects, the rotations' headroom) and draws PSNR
against the number of views per method with a 95 % bootstrap band over objects. With several suites,
the same tables over their objects together follow (the paper reports each suite; the pooled
intervals are this project's summary), then the headline: PUN's and the headroom's comparisons per
suite and together, in one table (``pun_lightning.app.reports.headline_md``), and how far the seeds go:
the seeds each method ran, their spread, and PUN's comparisons seed by seed (``seeds_md``).

``--pairs`` draws each object's PUN − baseline at 20 views (uniform, farthest and the reference's
radius-2 baselines), and against how often the object is cropped at the reference's radius 2: the share
of the frame's edge that the object covers in the radius-2 pool's views, read from the suite's banks
(the config's ``suites``), beside the same share at the evaluation radius.

``--headroom`` draws, per object with rotations of the lattice (``uniform-rotation``), each rotation's
PSNR at 20 views and uniform's, PUN's, the oracle's and all-eval's, all minus the rotations' mean: how
far any placement of 20 views moves this field, and where the policies fall in that range.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

import numpy as np
import yaml

from pun_lightning.app.reports import (
    fixed_set_views,
    headline_md,
    pool_suites,
    rotations_by_object,
    seeds_md,
    verdict_md,
)
from pun_lightning.avs.methods import get_method, observation_radius, without_radius
from pun_lightning.avs.reference import REFERENCE_RADIUS_M
from pun_lightning.avs.statistics import per_object
from pun_lightning.formats.banks import find_banks, load_bank, load_pool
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


#: The baselines of the paired figure, PUN − each at ``PAIR_VIEWS`` views.
PAIRS = ("uniform", "farthest", "random-ref", "tammes-ref", "tammes-ref@r2.732")
PAIR_VIEWS = 20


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


def cropped_share(rgba: np.ndarray) -> float:
    """How much of the object a frame cuts off, as the share of the frame's edge pixels that the
    silhouette (alpha ≥ 0.5) covers, the mean over (N, H, W, 4) views (alpha in [0, 1]): 0 when every
    view holds the whole object with a margin; it grows with the part of the object outside the frame."""
    alpha = rgba[..., 3] >= 0.5
    edge = np.concatenate([alpha[:, 0], alpha[:, -1], alpha[:, 1:-1, 0], alpha[:, 1:-1, -1]], axis=1)
    return float(edge.mean())


def bank_crops(banks: Path) -> dict[str, tuple[float, float]]:
    """Per object of a bank folder: ``cropped_share`` of its views (the bank's radius) and of its view
    pool at the reference's radius (``load_pool`` names a bank without one)."""
    crops = {}
    for path in find_banks(banks):
        bank = load_bank(path)
        near = load_pool(bank, REFERENCE_RADIUS_M)
        crops[bank.meta["object"]["name"]] = (cropped_share(bank.views.rgba), cropped_share(near.rgba))
    return crops


def pair_label(method: str) -> str:
    """``− tammes-ref\nat 2`` for a baseline observed at its own radius, ``− uniform`` for the others."""
    radius = observation_radius(method)
    return f"− {without_radius(method)}" + (f"\nat {radius:g}" if radius is not None else "")


def pairs_figure(rows_by_suite: dict[str, list[dict]], crops: dict[str, tuple[float, float]], path: Path) -> None:
    """Per suite, each object's PUN − baseline at ``PAIR_VIEWS`` views (dots) with the mean and its 95 %
    bootstrap interval over objects (bar); last, uniform − ``tammes-ref`` (radius 2) and PUN − uniform
    against how much of the frame's edge the object covers at radius 2 (``cropped_share``)."""
    figure = new_figure(figsize=(4.2 * (len(rows_by_suite) + 1), 3.8))
    spread = np.random.default_rng(0)
    for column, (suite, rows) in enumerate(rows_by_suite.items()):
        axes = figure.add_subplot(1, len(rows_by_suite) + 1, column + 1)
        pun = per_object(rows, "pun", PAIR_VIEWS)
        for position, baseline in enumerate(PAIRS):
            other = per_object(rows, baseline, PAIR_VIEWS)
            common = sorted(set(pun) & set(other))
            if not common:
                continue
            difference = np.array([pun[name] - other[name] for name in common])
            axes.scatter(position + spread.uniform(-0.12, 0.12, len(common)), difference, s=10, alpha=0.6)
            low, high = band(difference)
            mean = difference.mean()
            axes.errorbar(position + 0.3, mean, yerr=[[mean - low], [high - mean]], fmt="s", color="black", capsize=3)
        axes.axhline(0.0, color="grey", linewidth=0.8)
        axes.set_xticks(range(len(PAIRS)), [pair_label(name) for name in PAIRS], fontsize=7)
        axes.set_ylabel(f"PUN − baseline, PSNR@{PAIR_VIEWS} (dB)")
        axes.set_title(f"{suite}: {len(pun)} objects (bar: mean, 95 % over objects)", fontsize=9)
        axes.grid(alpha=0.3, axis="y")
    axes = figure.add_subplot(1, len(rows_by_suite) + 1, len(rows_by_suite) + 1)
    markers = dict(zip(rows_by_suite, "os^v", strict=False))
    for suite, rows in rows_by_suite.items():
        pun, uniform = per_object(rows, "pun", PAIR_VIEWS), per_object(rows, "uniform", PAIR_VIEWS)
        tammes = per_object(rows, "tammes-ref", PAIR_VIEWS)
        for label, first, second, colour in (
            ("uniform − tammes-ref (radius 2)", uniform, tammes, "C3"),
            ("PUN − uniform", pun, uniform, "C0"),
        ):
            common = sorted(set(first) & set(second) & set(crops))
            if common:
                x = [crops[name][1] for name in common]
                y = [first[name] - second[name] for name in common]
                axes.scatter(x, y, marker=markers[suite], color=colour, s=14, alpha=0.7, label=f"{label}, {suite}")
                correlation = np.corrcoef(x, y)[0, 1] if len(common) > 2 else np.nan
                print(f"{suite}: {label} against the edge covered at 2: r {correlation:+.2f}, {len(common)} objects")
    shares = [near for own, near in crops.values()]
    at_own = max((own for own, near in crops.values()), default=0.0)
    axes.axhline(0.0, color="grey", linewidth=0.8)
    axes.set_xlabel(f"edge of the frame covered at radius 2 (at 2.732: ≤ {at_own:.2f})", fontsize=8)
    axes.set_ylabel(f"PSNR@{PAIR_VIEWS} difference (dB)")
    axes.set_title(f"the radius effect against cropping ({len(shares)} objects)", fontsize=9)
    axes.grid(alpha=0.3)
    if axes.get_legend_handles_labels()[0]:
        axes.legend(fontsize=6)
    figure.tight_layout()
    print("written:", save_figure(figure, path, dpi=120))


#: The methods of the headroom figure, against the rotations of the lattice (all-eval at its 40 views).
HEADROOM = (("uniform", "x", "C1"), ("pun", "o", "C0"), ("pun-oracle", "^", "C2"), ("all-eval", "_", "black"))


def headroom_figure(rows_by_suite: dict[str, list[dict]], path: Path) -> None:
    """Per suite and object with rotations: the rotations' PSNR at ``PAIR_VIEWS`` views (grey) and the
    methods of ``HEADROOM``, each minus the object's mean over the rotations; objects in order of
    their rotations' spread."""
    figure = new_figure(figsize=(6.0 * len(rows_by_suite), 3.8))
    for column, (suite, rows) in enumerate(rows_by_suite.items()):
        axes = figure.add_subplot(1, len(rows_by_suite), column + 1)
        rotations, _ = rotations_by_object(rows, PAIR_VIEWS)  # the objects with all their rotations
        names = sorted(rotations, key=lambda name: np.ptp(rotations[name]))
        for position, name in enumerate(names):
            values = np.array(rotations[name])
            axes.scatter(
                np.full(len(values), position),
                values - values.mean(),
                color="grey",
                s=8,
                alpha=0.6,
                label="8 rotations of the lattice" if position == 0 else None,
            )
        for method, marker, colour in HEADROOM:
            fixed = get_method(method).fixed_set
            scores = per_object(rows, method, fixed_set_views(rows, method) if fixed else PAIR_VIEWS)
            shown = [
                (position, scores[name] - np.mean(rotations[name]))
                for position, name in enumerate(names)
                if name in scores
            ]
            if shown:
                x, y = zip(*shown, strict=True)
                label = f"{method} ({fixed_set_views(rows, method)} views)" if fixed else method
                axes.scatter(x, y, marker=marker, color=colour, s=28, label=label, zorder=3)
        axes.axhline(0.0, color="grey", linewidth=0.8)
        axes.set_xticks(range(len(names)), [name.replace("/proc-", " ") for name in names], rotation=60, fontsize=6)
        axes.set_ylabel(f"PSNR@{PAIR_VIEWS} − the rotations' mean (dB)")
        axes.set_title(f"{suite}: the headroom of 20 views, {len(names)} objects", fontsize=9)
        axes.grid(alpha=0.3, axis="y")
        axes.legend(fontsize=6)
    figure.tight_layout()
    print("written:", save_figure(figure, path, dpi=120))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", type=Path, default=Path("runs/avs/quickstart_verdict"))
    parser.add_argument("--out", type=Path, default=Path("docs/images/verdict_curves.png"))
    parser.add_argument(
        "--config",
        type=Path,
        default=Path("configs/avs/quickstart_verdict.yaml"),
        help="the run's config (its methods give the order of the rows; its suites' banks, the crops)",
    )
    parser.add_argument("--pairs", type=Path, default=None, help="also draw the per-object paired figure here")
    parser.add_argument("--headroom", type=Path, default=None, help="also draw the rotations' headroom figure here")
    options = parser.parse_args()
    config = yaml.safe_load(options.config.read_text()) if options.config.is_file() else {}
    order = config.get("methods")
    listed = list(config.get("suites") or {})  # the config's order (NUM-inst first), then any others by name
    suites = sorted(
        (path for path in options.run.iterdir() if (path / "cells").is_dir() or (path / "scores.csv").is_file()),
        key=lambda path: (listed.index(path.name) if path.name in listed else len(listed), path.name),
    )
    figure = new_figure(figsize=(5.2 * len(suites), 3.8))
    rows_by_suite = {}
    for column, suite in enumerate(suites):
        rows = rows_by_suite[suite.name] = read_rows(suite)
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
    if len(rows_by_suite) > 1:  # the suites' objects together, each named with its suite
        every = pool_suites(rows_by_suite)
        names = " and ".join(rows_by_suite)
        print(f"## {names} together: {len({r['object'] for r in every})} objects\n\n{verdict_md(every, order=order)}\n")
    print(
        "## The headline\n\nPSNR, method − baseline, mean over the objects both ran [95 % bootstrap interval "
        f"over objects], wins:\n\n{headline_md(rows_by_suite)}\n"
    )
    print(f"## Seed by seed\n\n{seeds_md(rows_by_suite, order=order)}\n")
    print("written:", save_figure(figure, options.out, dpi=120))
    if options.pairs is not None:
        crops = {}
        for name, keys in (config.get("suites") or {}).items():
            banks = Path(keys.get("banks", ""))
            if name not in rows_by_suite:
                continue
            if banks.is_dir():
                crops.update(bank_crops(banks))
            else:
                print(
                    f"{name}: no banks at {banks} (python -m data_gen bank --config {keys.get('bank_config')} "
                    f"makes them): the cropping panel of {options.pairs} leaves this suite out",
                    file=sys.stderr,
                )
        pairs_figure(rows_by_suite, crops, options.pairs)
    if options.headroom is not None:
        headroom_figure(rows_by_suite, options.headroom)


if __name__ == "__main__":
    main()
