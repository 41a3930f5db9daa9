"""How spread out a method's first k views are, and what that does to the field's score at k views.

    python studies/verdict/view_spread.py --run studies/verdict/results \\
        [--methods random pun uniform farthest] [--views 5 10 20] [--out studies/verdict/figures/verdict_spread.png]

Reads each suite's selection logs (``<run>/<suite>/logs/``) and the cells scored from them
(``<run>/<suite>/cells/``, the same file name). For the first k views of each log it measures

- ``nn``: the mean angle from each view to its nearest other one (larger: more spread out);
- ``overlap``: the mean number of other views within 60° of each (the neighbours that see much of the
  same surface);
- ``cov``: the mean, over the 40 evaluation frames, of the angle to the nearest chosen view;

beside the cell's PSNR, ``acc`` (the mean distance from the field's surface points to the mesh,
lower is better) and ``vis`` (the share of the mesh's faces the views see) at k views. Per method it
prints the means over the object-seeds that every named method has a log of (the same objects and
seeds for all), then, within an object-seed (each value minus the mean over the methods), Pearson r of
PSNR with each measure and a 95 % bootstrap interval over the object-seeds. Those correlations are
between methods; the last lines of each k hold the method fixed: per method, over the objects it has
two or more seeds of, r of PSNR with ``nn`` from seed to seed (each value minus the object's mean over
its seeds). ``--out`` draws, per k, PSNR minus its object-seed's mean against ``nn``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from pun_lightning.avs.rollout import SelectionLog
from pun_lightning.geometry import angular_distance, load_eval_poses
from pun_lightning.plots import new_figure, save_figure

MEASURES = ("nn", "overlap", "cov", "acc", "vis")
NEIGHBOUR_DEG = 60.0


def spread(directions: np.ndarray, eval_directions: np.ndarray) -> dict[str, float]:
    """``nn``, ``overlap`` and ``cov`` (module docstring) of (k, 3) view directions (camera positions)."""
    angles = np.degrees(angular_distance(directions, directions))
    np.fill_diagonal(angles, np.inf)
    nearest_chosen = np.degrees(angular_distance(eval_directions, directions).min(axis=1))
    nn = float(angles.min(axis=1).mean()) if len(directions) > 1 else float("nan")
    overlap = float((angles < NEIGHBOUR_DEG).sum(axis=1).mean())
    return {"nn": nn, "overlap": overlap, "cov": float(nearest_chosen.mean())}


def read_rows(run: Path, methods: list[str], views: list[int]) -> list[dict]:
    """One row per (suite, object, seed, method, k) whose log and cell are both in ``run``."""
    eval_directions = load_eval_poses().c2w[:, :3, 3]
    rows = []
    for suite in sorted(path.parent.name for path in run.glob("*/logs")):
        for log in sorted((run / suite / "logs").glob("*.json")):
            obj, method, seed = log.stem.rsplit("__", 2)
            cell = run / suite / "cells" / log.name
            if method not in methods or not cell.is_file():
                continue
            steps = SelectionLog.load(log).steps
            directions = np.array([np.asarray(step["c2w"])[:3, 3] for step in steps])
            scores = json.loads(cell.read_text())["scores"]
            for k in views:
                if str(k) not in scores or len(directions) < k:
                    continue
                rows.append({"suite": suite, "object": obj, "seed": seed, "method": method, "k": k,
                             **spread(directions[:k], eval_directions),
                             **{name: scores[str(k)][name] for name in ("psnr", "acc", "vis")}})  # fmt: skip
    return rows


def balanced(rows: list[dict], methods: list[str], k: int) -> list[list[dict]]:
    """The object-seeds at k views that every method has a row of, each as its rows in ``methods``' order."""
    groups: dict[tuple, dict[str, dict]] = {}
    for row in rows:
        if row["k"] == k:
            groups.setdefault((row["suite"], row["object"], row["seed"]), {})[row["method"]] = row
    return [[group[m] for m in methods] for _, group in sorted(groups.items()) if set(methods) <= set(group)]


def within(groups: list[list[dict]], name: str) -> np.ndarray:
    """(G, M) ``name`` per object-seed and method, minus the object-seed's mean over the methods."""
    values = np.array([[row[name] for row in group] for group in groups], dtype=float)
    return values - values.mean(axis=1, keepdims=True)


def within_r(groups: list[list[dict]], name: str, resamples: int = 5_000, seed: int = 0) -> tuple[float, float, float]:
    """Pearson r of PSNR with ``name`` within object-seeds, and a 95 % bootstrap interval over object-seeds."""
    psnr, other = within(groups, "psnr"), within(groups, name)
    r = float(np.corrcoef(psnr.ravel(), other.ravel())[0, 1])
    rng = np.random.default_rng(seed)
    draws = []
    for _ in range(resamples):
        pick = rng.integers(0, len(groups), len(groups))
        draws.append(np.corrcoef(psnr[pick].ravel(), other[pick].ravel())[0, 1])
    low, high = np.nanpercentile(draws, [2.5, 97.5])
    return r, float(low), float(high)


def seed_to_seed_r(rows: list[dict], method: str, k: int) -> tuple[float, int]:
    """Pearson r of PSNR with ``nn`` over one method's seeds of an object (each minus the object's mean),
    over the objects with two or more seeds; and how many object-seeds that is."""
    by_object: dict[tuple, list[dict]] = {}
    for row in rows:
        if row["method"] == method and row["k"] == k:
            by_object.setdefault((row["suite"], row["object"]), []).append(row)
    psnr, nn = [], []
    for group in by_object.values():
        if len(group) >= 2:
            for values, name in ((psnr, "psnr"), (nn, "nn")):
                column = np.array([row[name] for row in group], dtype=float)
                values.extend(column - column.mean())
    return (float(np.corrcoef(psnr, nn)[0, 1]) if len(psnr) > 2 else float("nan")), len(psnr)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", default="studies/verdict/results")
    parser.add_argument("--methods", nargs="+", default=["random", "pun", "uniform", "farthest"])
    parser.add_argument("--views", nargs="+", type=int, default=[5, 10, 20])
    parser.add_argument("--out", default=None, help="a figure: PSNR minus the object-seed's mean against nn")
    options = parser.parse_args()
    rows = read_rows(Path(options.run), options.methods, options.views)
    figure = new_figure(figsize=(3.4 * len(options.views), 3.0)) if options.out else None
    colours = ("tab:orange", "tab:red", "tab:blue", "tab:green", "tab:purple", "tab:brown")
    print(f"# View spread against the score ({options.run}; methods {', '.join(options.methods)})\n")
    for column, k in enumerate(options.views):
        groups = balanced(rows, options.methods, k)
        objects = len({(group[0]["suite"], group[0]["object"]) for group in groups})
        print(f"## {k} views: {len(groups)} object-seeds ({objects} objects) with a log of every method\n")
        print("| method | nn (°) | overlap | cov (°) | acc | vis | PSNR |")
        print("|---|---:|---:|---:|---:|---:|---:|")
        for index, method in enumerate(options.methods):
            means = {name: np.mean([group[index][name] for group in groups]) for name in (*MEASURES, "psnr")}
            print(f"| {method} | {means['nn']:.1f} | {means['overlap']:.2f} | {means['cov']:.1f} | {means['acc']:.3f} "
                  f"| {means['vis']:.3f} | {means['psnr']:.2f} |")  # fmt: skip
        print()
        for name in MEASURES:
            r, low, high = within_r(groups, name)
            print(f"- within an object-seed, r(PSNR, {name}) = {r:+.2f} [{low:+.2f}, {high:+.2f}]")
        print()
        for method in options.methods:
            r, count = seed_to_seed_r(rows, method, k)
            print(f"- {method}, seed to seed within an object: r(PSNR, nn) = {r:+.2f} ({count} object-seeds)")
        print()
        if figure is not None and groups:
            axes = figure.add_subplot(1, len(options.views), column + 1)
            nn, psnr = within(groups, "nn"), within(groups, "psnr")
            for index, method in enumerate(options.methods):
                axes.scatter(nn[:, index], psnr[:, index], s=8, alpha=0.6, color=colours[index % len(colours)],
                             label=method)  # fmt: skip
            axes.axhline(0.0, color="grey", linewidth=0.5)
            axes.axvline(0.0, color="grey", linewidth=0.5)
            axes.set_title(f"{k} views ({len(groups)} object-seeds)", fontsize=8)
            axes.set_xlabel("nearest-neighbour angle − object-seed mean (°)", fontsize=7)
            if column == 0:
                axes.set_ylabel("PSNR − object-seed mean (dB)", fontsize=7)
                axes.legend(fontsize=6)
            axes.tick_params(labelsize=6)
    if figure is not None:
        figure.tight_layout()
        print("written:", save_figure(figure, options.out))


if __name__ == "__main__":
    main()
