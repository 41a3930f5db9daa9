"""How spread out each sweep cell's chosen views are, against the PSNR they reach.

    python studies/ablations/sweep_spread.py --config configs/sweeps/anchors.yaml --out \\
        studies/ablations/figures/anchors_spread.png

For every finished cell of a sweep and every object it scored, the chosen views' mean angle to their
nearest other chosen view (larger: more spread out) and the PSNR at the cell's final view count.
Prints, per variant, the mean spread and PSNR over its cells (training seeds) and objects, with the
same spread for a Fibonacci sphere of as many views (the `uniform` method's set); then, per object,
the Pearson correlation of spread and PSNR across the cells. Draws one panel per object: PSNR
against spread, a colour per variant. Reads the cells' selection logs and results only (no model,
no rendering).
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict

import numpy as np

from pun_lightning.app.sweep import load_sweep_config, plan
from pun_lightning.app.sweep.config import variant_of
from pun_lightning.app.sweep.stages import CELL_DONE
from pun_lightning.avs.rollout import SelectionLog, log_name
from pun_lightning.geometry import angular_distance
from pun_lightning.geometry.samplers import fibonacci_sphere
from pun_lightning.plots import new_figure, save_figure


def nearest_neighbour_deg(directions: np.ndarray) -> float:
    """Mean angle (degrees) from each direction to its nearest other one."""
    unit = directions / np.linalg.norm(directions, axis=1, keepdims=True)
    angles = np.degrees(angular_distance(unit, unit))
    np.fill_diagonal(angles, np.inf)
    return float(angles.min(axis=1).mean())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", required=True, help="a sweep config whose cells have run")
    parser.add_argument("--method", default="pun")
    parser.add_argument("--out", default=None, help="figure path (default: <out_dir>/spread.png)")
    options = parser.parse_args()
    config = load_sweep_config(options.config)
    work = plan(config)
    points: dict[str, list[tuple[str, float, float]]] = defaultdict(list)  # variant → (object, spread, psnr)
    views = None
    for cell in work.cells:
        path = work.out / "cells" / cell.name / CELL_DONE
        if cell.name is None or not path.is_file():
            continue
        record = json.loads(path.read_text())
        label = " · ".join(f"{key.partition('.')[2]}={value}" for key, value in
                           variant_of(cell.overrides, config.seed_keys).items()) or "(base)"  # fmt: skip
        rows = [row for row in record["rows"] if row["method"] == options.method]
        final = max(row["views"] for row in rows)
        for row in rows:
            if row["views"] != final:
                continue
            log = SelectionLog.load(work.out / "cells" / cell.name / "evaluate" / "logs" /
                                    log_name(row["object"], options.method, row["seed"]))  # fmt: skip
            positions = log.c2w[:final, :3, 3]
            views = len(positions)
            points[label].append((row["object"], nearest_neighbour_deg(positions), row["psnr"]))
    if not points:
        raise SystemExit(f"{work.out}: no finished cells with {options.method} rows")
    fibonacci = nearest_neighbour_deg(fibonacci_sphere(views))
    print(f"{'variant':<44} {'cells×objects':>13} {'spread (°)':>11} {'PSNR':>7}")
    for label, entries in points.items():
        spreads, psnrs = np.array([e[1] for e in entries]), np.array([e[2] for e in entries])
        print(f"{label:<44} {len(entries):>13} {spreads.mean():>6.1f} ± {spreads.std():<3.1f} {psnrs.mean():>7.2f}")
    print(f"{'a Fibonacci sphere of ' + str(views) + ' views (uniform)':<44} {'':>13} {fibonacci:>6.1f}")
    objects = sorted({entry[0] for entries in points.values() for entry in entries})
    figure = new_figure(figsize=(3.4 * len(objects), 3.0))
    colours = dict(zip(points, ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown",
                                "tab:pink", "tab:grey"), strict=False))  # fmt: skip
    for column, name in enumerate(objects):
        axes = figure.add_subplot(1, len(objects), column + 1)
        pairs = [(spread, psnr) for entries in points.values() for obj, spread, psnr in entries if obj == name]
        spreads, psnrs = np.array(pairs).T
        r = float(np.corrcoef(spreads, psnrs)[0, 1]) if len(pairs) > 2 and spreads.std() > 0 else float("nan")
        print(f"{name}: Pearson r(spread, PSNR) over {len(pairs)} cells = {r:+.2f}")
        for label, entries in points.items():
            mine = [(spread, psnr) for obj, spread, psnr in entries if obj == name]
            if mine:
                axes.scatter(*np.array(mine).T, color=colours.get(label, "k"), s=20, label=label)
        axes.axvline(fibonacci, color="k", linestyle=":", linewidth=1, label="Fibonacci (uniform) spread")
        axes.set_title(f"{name}  (r = {r:+.2f})", fontsize=8)
        axes.set_xlabel(f"mean nearest-neighbour angle of the {views} views (°)", fontsize=7)
        if column == 0:
            axes.set_ylabel(f"PSNR@{views} (dB)", fontsize=7)
            axes.legend(fontsize=5, loc="lower right")
        axes.tick_params(labelsize=6)
    figure.tight_layout()
    print("written:", save_figure(figure, options.out or work.out / "spread.png"))


if __name__ == "__main__":
    main()
