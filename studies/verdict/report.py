"""The verdict's report, regenerated from the committed cells: tables, then curves, pairs and headroom.

    python studies/verdict/report.py

Reads each suite's cells (``results/<suite>/cells/*.json``: one record per object, method and seed,
its scores at each number of views) and writes ``verdict.md``: per suite the paper's Table 1 layout with
PUN's paired differences (``pun_lightning.app.reports.verdict_md``), the same over both suites' objects
together, the headline comparisons and the seed-by-seed split. Which comparisons matter is data of this
study (``comparisons.yaml``), not code. The figures go to ``figures/``: PSNR against the number of views
with 95 % bootstrap bands over objects (``verdict_curves.png``), each object's PUN − baseline at 20
views (``verdict_pairs.png``) and the headroom of the lattice's rotations (``verdict_headroom.png``).

The pairs figure's last panel, the radius effect against cropping, reads the suites' view banks (the
config's ``suites``); without them it is left out and the report says how to render them.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from pun_lightning.app.reports import (
    better_coverage,
    fixed_set_views,
    in_order,
    rotations_by_object,
    verdict_md,
)
from pun_lightning.avs.methods import get_method, method_names, observation_radius, without_radius
from pun_lightning.avs.plans import REFERENCE_RADIUS_M
from pun_lightning.avs.statistics import object_difference, per_object
from pun_lightning.formats.banks import find_banks, load_bank, load_pool
from pun_lightning.plots import new_figure, save_figure

HERE = Path(__file__).resolve().parent


def read_rows(suite: Path) -> list[dict[str, Any]]:
    """A suite's rows, one per cell and number of views, in the order of the cells' file names (the
    bootstrap draws objects by position, so the order is part of the report)."""
    rows = []
    for path in sorted((suite / "cells").glob("*.json")):
        record = json.loads(path.read_text())
        timing = record["timing"]
        for k, values in record["scores"].items():
            rows.append({"object": timing["object"], "method": record["method"], "seed": timing["seed"],
                         "views": int(k), **values})  # fmt: skip
    return rows


def pool_suites(rows_by_suite: dict[str, list[dict[str, Any]]]) -> list[dict[str, Any]]:
    """The suites' rows together, each object named with its suite (``num-inst:airplane/proc-0003``), so
    that objects of the same name in two suites stay two objects."""
    return [{**row, "object": f"{suite}:{row['object']}"} for suite, rows in rows_by_suite.items() for row in rows]


def summary_scores(rows: list[dict[str, Any]], method: str, views: int) -> dict[str, float]:
    """Per object, a method's PSNR at ``views`` (a fixed set at its own count), or a summary: ``@better``
    the better coverage baseline on the objects all ran, ``@mean`` / ``@best`` the rotations' mean / best."""
    if method == "@better":
        better, both = better_coverage(rows, views)
        return {name: v for name, v in per_object(rows, better, views).items() if name in both} if better else {}
    if method in ("@mean", "@best"):
        rotations, _ = rotations_by_object(rows, views)
        reduce = np.max if method == "@best" else np.mean
        return {name: float(reduce(values)) for name, values in rotations.items()}
    if get_method(method).fixed_set:
        views = fixed_set_views(rows, method) or 40
    return per_object(rows, method, views)


def label(method: str, rows: list[dict[str, Any]]) -> str:
    """A comparison's name for a method or a summary (``@better``, ``@mean``, ``@best``)."""
    if method == "@better":
        return "the better of " + " and ".join(f"`{m}`" for m in method_names(coverage=True))
    if method in ("@mean", "@best"):
        return f"the {method[1:]} of the rotations"
    if get_method(method).fixed_set:
        return f"`{method}` ({fixed_set_views(rows, method)} views)"
    radius = observation_radius(method)
    return f"`{without_radius(method)}` at {radius:g}" if radius is not None else f"`{method}`"


def headline_md(headline: list[list], rows_by_suite: dict[str, list[dict[str, Any]]]) -> str:
    """Each ``[method, baseline, views]`` of ``headline`` per suite and over the suites' objects together
    (mean over the objects both ran [95 % bootstrap interval over objects], wins); rows no suite can pair
    are left out."""
    suites = {name: rows for name, rows in rows_by_suite.items() if rows}
    every = [row for rows in suites.values() for row in rows]
    if len(suites) > 1:
        suites["both suites"] = pool_suites(suites)
    lines = ["| comparison | views | " + " | ".join(suites) + " |", "|---|---:|" + "---|" * len(suites)]
    for method, base, views in headline:
        cells = [object_difference(summary_scores(rows, method, views), summary_scores(rows, base, views))
                 for rows in suites.values()]  # fmt: skip
        if any(cell != "–" for cell in cells):
            lines.append(f"| {label(method, every)} − {label(base, every)} | {views} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def seeds_md(pairs: list[list[str]], rows_by_suite: dict[str, list[dict[str, Any]]], views: int = 20,
             order: list[str] | None = None) -> str:  # fmt: skip
    """How far the seeds go, at ``views`` views: per method (not the fixed sets, not the lattice's
    rotations, whose seed is a rotation), how many objects ran 1, 2, 3, ... seeds and the std over seeds of
    one object's PSNR (mean and max over the objects with two or more); then each ``[method, baseline]``
    of ``pairs`` seed by seed (seed s − seed s, on the objects both ran with it) beside the mean over
    seeds, per suite and over the suites' objects together. Methods in ``order``, then the rows' order."""
    suites = {name: rows for name, rows in rows_by_suite.items() if rows}
    every = pool_suites(suites) if len(suites) > 1 else next(iter(suites.values()), [])
    psnr: dict[tuple[str, str], dict[int, float]] = {}
    for row in every:
        if row["views"] == views and np.isfinite(row.get("psnr", np.nan)):
            psnr.setdefault((row["method"], row["object"]), {})[int(row["seed"])] = float(row["psnr"])
    methods = in_order(list(dict.fromkeys(method for method, _ in psnr)), order)
    methods = [m for m in methods if not (get_method(m).rotation or get_method(m).fixed_set)]
    most = max((len(seeds) for (m, _), seeds in psnr.items() if m in methods), default=1)
    lines = [
        f"Seeds scored at {views} views, per method (the objects of every suite):",
        "",
        "| method | objects | with " + " / ".join(str(n) for n in range(1, most + 1)) + " seeds "
        f"| std over seeds of an object's PSNR@{views}: mean (max) |",
        "|---|---:|---|---|",
    ]
    for method in methods:
        runs = [seeds for (m, _), seeds in psnr.items() if m == method]
        counts = " / ".join(str(sum(len(seeds) == n for seeds in runs)) for n in range(1, most + 1))
        stds = [float(np.std(list(seeds.values()), ddof=1)) for seeds in runs if len(seeds) > 1]
        spread = f"{np.mean(stds):.2f} ({np.max(stds):.2f}), {len(stds)} object{'s' * (len(stds) > 1)}" if stds else ""
        lines.append(f"| {method} | {len(runs)} | {counts} | {spread} |")
    seeds = sorted({int(row["seed"]) for row in every if row["method"] in methods})
    if len(suites) > 1:
        suites["both suites"] = every
    table = [
        "",
        f"Seed by seed at {views} views (seed s − seed s on the objects both ran with it; last, the headline's "
        "mean over each object's seeds):",
        "",
        "| comparison | seed | " + " | ".join(suites) + " |",
        "|---|---|" + "---|" * len(suites),
    ]
    for method, base in pairs:
        for seed in [*seeds, None]:
            cells = []
            for rows in suites.values():
                chosen = rows if seed is None else [row for row in rows if int(row["seed"]) == seed]
                cells.append(object_difference(per_object(chosen, method, views), per_object(chosen, base, views)))
            if any(cell != "–" for cell in cells):
                which = "mean over seeds" if seed is None else str(seed)
                table.append(f"| {label(method, every)} − {label(base, every)} | {which} | " + " | ".join(cells) + " |")
    return "\n".join(lines + (table if len(table) > 5 else []))


def band(values: np.ndarray, resamples: int = 2000) -> tuple[float, float]:
    draws = np.random.default_rng(0).integers(0, len(values), (resamples, len(values)))
    return tuple(np.percentile(values[draws].mean(axis=1), [2.5, 97.5]))


def curves_figure(rows_by_suite: dict[str, list[dict[str, Any]]], curves: list[str], path: Path) -> Path:
    """Per suite, PSNR against the number of views for each method of ``curves`` (a reference baseline
    dashed) with a 95 % bootstrap band over objects, and the fixed set's mean as a line."""
    figure = new_figure(figsize=(5.2 * len(rows_by_suite), 3.8))
    for column, (suite, rows) in enumerate(rows_by_suite.items()):
        axes = figure.add_subplot(1, len(rows_by_suite), column + 1)
        for method in curves:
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
            style = "--" if get_method(method).radius_m is not None else "-"
            (line,) = axes.plot(ks, means, style, marker="o", markersize=3, label=method)
            axes.fill_between(ks, lows, highs, color=line.get_color(), alpha=0.12)
        for bound in method_names(fixed_set=True):
            upper = per_object(rows, bound, fixed_set_views(rows, bound) or 40)
            if upper:
                views = fixed_set_views(rows, bound)
                axes.axhline(
                    np.mean(list(upper.values())), color="grey", linestyle=":", label=f"{bound} ({views} views)"
                )
        objects = len({r["object"] for r in rows})
        axes.set_title(f"{suite}: {objects} objects (band: 95 % over objects)", fontsize=9)
        axes.set_xlabel("number of views")
        axes.set_ylabel("PSNR (dB)")
        axes.grid(alpha=0.3)
        axes.legend(fontsize=6)
    figure.tight_layout()
    return save_figure(figure, path, dpi=120)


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


def write_crops(crops: dict[str, tuple[float, float]], path: Path) -> None:
    """The crops as ``object,own_radius,reference_radius`` rows, so the figure is redrawn without banks."""
    lines = [
        "object,own_radius,reference_radius",
        *(f"{n},{own!r},{near!r}" for n, (own, near) in sorted(crops.items())),
    ]
    path.write_text("\n".join(lines) + "\n")


def read_crops(path: Path) -> dict[str, tuple[float, float]]:
    rows = [line.split(",") for line in path.read_text().splitlines()[1:] if line]
    return {name: (float(own), float(near)) for name, own, near in rows}


def pair_label(method: str) -> str:
    """``− tammes-ref\\nat 2`` for a baseline observed at its own radius, ``− uniform`` for the others."""
    radius = observation_radius(method)
    return f"− {without_radius(method)}" + (f"\nat {radius:g}" if radius is not None else "")


def pairs_figure(rows_by_suite: dict[str, list[dict[str, Any]]], comparisons: dict[str, Any],
                 crops: dict[str, tuple[float, float]], path: Path) -> tuple[Path, list[str]]:  # fmt: skip
    """Per suite, each object's headline method − each ``pairs`` baseline at ``pair_views`` views (dots)
    with the mean and its 95 % bootstrap interval over objects (bar); last, with ``crops``, the lattice −
    ``cropped_baseline`` (radius 2) and the headline method − the lattice against how much of the frame's
    edge the object covers at radius 2 (``cropped_share``). Returns the figure and the correlations."""
    views, pairs = comparisons["pair_views"], comparisons["pairs"]
    headline, lattice = method_names(headline=True)[0], method_names(lattice=True)[0]
    cropped = comparisons["cropped_baseline"]
    panels = len(rows_by_suite) + bool(crops)
    figure = new_figure(figsize=(4.2 * panels, 3.8))
    spread = np.random.default_rng(0)
    for column, (suite, rows) in enumerate(rows_by_suite.items()):
        axes = figure.add_subplot(1, panels, column + 1)
        chosen = per_object(rows, headline, views)
        for position, baseline in enumerate(pairs):
            other = per_object(rows, baseline, views)
            common = sorted(set(chosen) & set(other))
            if not common:
                continue
            difference = np.array([chosen[name] - other[name] for name in common])
            axes.scatter(position + spread.uniform(-0.12, 0.12, len(common)), difference, s=10, alpha=0.6)
            low, high = band(difference)
            mean = difference.mean()
            axes.errorbar(position + 0.3, mean, yerr=[[mean - low], [high - mean]], fmt="s", color="black", capsize=3)
        axes.axhline(0.0, color="grey", linewidth=0.8)
        axes.set_xticks(range(len(pairs)), [pair_label(name) for name in pairs], fontsize=7)
        axes.set_ylabel(f"{headline} − baseline, PSNR@{views} (dB)")
        axes.set_title(f"{suite}: {len(chosen)} objects (bar: mean, 95 % over objects)", fontsize=9)
        axes.grid(alpha=0.3, axis="y")
    correlations = []
    if crops:
        axes = figure.add_subplot(1, panels, panels)
        markers = dict(zip(rows_by_suite, "os^v", strict=False))
        for suite, rows in rows_by_suite.items():
            first_set, lattice_set = per_object(rows, headline, views), per_object(rows, lattice, views)
            for name, first, second, colour in (
                (f"{lattice} − {cropped} (radius 2)", lattice_set, per_object(rows, cropped, views), "C3"),
                (f"{headline} − {lattice}", first_set, lattice_set, "C0"),
            ):
                common = sorted(set(first) & set(second) & set(crops))
                if common:
                    x = [crops[n][1] for n in common]
                    y = [first[n] - second[n] for n in common]
                    axes.scatter(x, y, marker=markers[suite], color=colour, s=14, alpha=0.7, label=f"{name}, {suite}")
                    r = np.corrcoef(x, y)[0, 1] if len(common) > 2 else np.nan
                    correlations.append(
                        f"{suite}: {name} against the edge covered at 2: r {r:+.2f}, {len(common)} objects"
                    )
        at_own = max((own for own, _ in crops.values()), default=0.0)
        axes.axhline(0.0, color="grey", linewidth=0.8)
        axes.set_xlabel(f"edge of the frame covered at radius 2 (at 2.732: ≤ {at_own:.2f})", fontsize=8)
        axes.set_ylabel(f"PSNR@{views} difference (dB)")
        axes.set_title(f"the radius effect against cropping ({len(crops)} objects)", fontsize=9)
        axes.grid(alpha=0.3)
        if axes.get_legend_handles_labels()[0]:
            axes.legend(fontsize=6)
    figure.tight_layout()
    return save_figure(figure, path, dpi=120), correlations


def headroom_figure(rows_by_suite: dict[str, list[dict[str, Any]]], comparisons: dict[str, Any], path: Path) -> Path:
    """Per suite and object with rotations: the rotations' PSNR at ``pair_views`` views (grey) and the
    ``headroom`` methods, each minus the object's mean over the rotations; objects in order of their
    rotations' spread."""
    views = comparisons["pair_views"]
    figure = new_figure(figsize=(6.0 * len(rows_by_suite), 3.8))
    for column, (suite, rows) in enumerate(rows_by_suite.items()):
        axes = figure.add_subplot(1, len(rows_by_suite), column + 1)
        rotations, _ = rotations_by_object(rows, views)  # the objects with all their rotations
        names = sorted(rotations, key=lambda name: np.ptp(rotations[name]))
        for position, name in enumerate(names):
            values = np.array(rotations[name])
            axes.scatter(np.full(len(values), position), values - values.mean(), color="grey", s=8, alpha=0.6,
                         label=f"{len(values)} rotations of the lattice" if position == 0 else None)  # fmt: skip
        for method, marker, colour in comparisons["headroom"]:
            fixed = get_method(method).fixed_set
            scores = per_object(rows, method, fixed_set_views(rows, method) if fixed else views)
            shown = [(p, scores[n] - np.mean(rotations[n])) for p, n in enumerate(names) if n in scores]
            if shown:
                x, y = zip(*shown, strict=True)
                name = f"{method} ({fixed_set_views(rows, method)} views)" if fixed else method
                axes.scatter(x, y, marker=marker, color=colour, s=28, label=name, zorder=3)
        axes.axhline(0.0, color="grey", linewidth=0.8)
        axes.set_xticks(range(len(names)), [name.replace("/proc-", " ") for name in names], rotation=60, fontsize=6)
        axes.set_ylabel(f"PSNR@{views} − the rotations' mean (dB)")
        axes.set_title(f"{suite}: the headroom of {views} views, {len(names)} objects", fontsize=9)
        axes.grid(alpha=0.3, axis="y")
        axes.legend(fontsize=6)
    figure.tight_layout()
    return save_figure(figure, path, dpi=120)


def report(run: Path, config: dict[str, Any], comparisons: dict[str, Any]) -> tuple[str, dict[str, list[dict]]]:
    """The verdict's tables (markdown) from the suites' cells under ``run``, suites in the config's order,
    and the rows by suite."""
    order = config.get("methods")
    rows_by_suite = {name: read_rows(run / name) for name in config["suites"] if (run / name / "cells").is_dir()}
    parts = [f"## {suite}: {len({r['object'] for r in rows})} objects\n\n{verdict_md(rows, order=order)}\n"
             for suite, rows in rows_by_suite.items()]  # fmt: skip
    if len(rows_by_suite) > 1:  # the suites' objects together, each named with its suite
        every = pool_suites(rows_by_suite)
        names = " and ".join(rows_by_suite)
        parts.append(f"## {names} together: {len({r['object'] for r in every})} objects\n\n"
                     f"{verdict_md(every, order=order)}\n")  # fmt: skip
    parts.append(
        "## The headline\n\nPSNR, method − baseline, mean over the objects both ran [95 % bootstrap interval "
        f"over objects], wins:\n\n{headline_md(comparisons['headline'], rows_by_suite)}\n"
    )
    parts.append(f"## Seed by seed\n\n{seeds_md(comparisons['seed_pairs'], rows_by_suite, order=order)}\n")
    return "\n".join(parts), rows_by_suite


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--run", type=Path, default=HERE / "results", help="the protocol run's folder (its suites' cells)"
    )
    parser.add_argument("--config", type=Path, default=Path("configs/avs/quickstart_verdict.yaml"),
                        help="its methods order the rows, its suites' banks give the crops")  # fmt: skip
    parser.add_argument("--comparisons", type=Path, default=HERE / "comparisons.yaml")
    parser.add_argument("--out", type=Path, default=HERE / "verdict.md")
    parser.add_argument("--figures", type=Path, default=HERE / "figures")
    parser.add_argument("--crops", type=Path, default=HERE / "results" / "crops.csv",
                        help="each object's cropped share, written from the banks, read without them")  # fmt: skip
    options = parser.parse_args()
    config = yaml.safe_load(options.config.read_text())
    comparisons = yaml.safe_load(options.comparisons.read_text())
    text, rows_by_suite = report(options.run, config, comparisons)
    options.out.write_text(text + "\n")
    print("written:", options.out)
    print("written:", curves_figure(rows_by_suite, comparisons["curves"], options.figures / "verdict_curves.png"))
    crops = {}
    for name, keys in config["suites"].items():
        banks = Path(keys.get("banks", ""))
        if name in rows_by_suite and banks.is_dir():
            crops.update(bank_crops(banks))
    if crops:
        write_crops(crops, options.crops)
    elif options.crops.is_file():
        crops = read_crops(options.crops)
    if crops:
        figure, correlations = pairs_figure(rows_by_suite, comparisons, crops, options.figures / "verdict_pairs.png")
        print("\n".join(correlations))
        print("written:", figure)
    else:
        print(
            f"no view banks at the config's suites' banks and no {options.crops}: render the banks "
            "(python -m data_gen bank --config <the suite's bank_config>) to draw verdict_pairs.png",
            file=sys.stderr,
        )
    print("written:", headroom_figure(rows_by_suite, comparisons, options.figures / "verdict_headroom.png"))


if __name__ == "__main__":
    main()
