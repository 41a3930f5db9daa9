"""The radiance field's upper bound against its grid, and uniform views per backbone.

Reads the cells of ``configs/sweeps/upper_bound.yaml`` and ``configs/sweeps/backbones.yaml`` (run them
first: ``python -m pun_lightning sweep run --config ...``), prints each cell's PSNR per object and
its seconds per object, and writes studies/backbones/figures/upper_bound.png.

    python studies/backbones/upper_bound.py
"""

from __future__ import annotations

import collections
import csv
import json
from pathlib import Path

import numpy as np

from pun_lightning.app.sweep import load_sweep_config, plan
from pun_lightning.plots import new_figure, save_figure

GRID = "evaluate.radiance_field.resolution"
STEPS = "evaluate.radiance_field.iterations"


def upper_bounds() -> dict[tuple[int, int], tuple[dict[str, float], float]]:
    """(resolution, steps) → ({object: all-eval PSNR}, seconds per object)."""
    config = load_sweep_config("configs/sweeps/upper_bound.yaml")
    found = {}
    for cell in plan(config).cells:
        path = Path(config.out_dir) / "cells" / cell.name / "result.json"
        if path.is_file():
            record = json.loads(path.read_text())
            rows = [row for row in record["rows"] if row["method"] == "all-eval"]
            found[cell.overrides[GRID], cell.overrides[STEPS]] = (
                {row["object"]: row["psnr"] for row in rows},
                record["evaluate_s"] / len(rows),
            )
    return found


def uniform_curves() -> dict[str, dict[tuple[str, int], float]]:
    """backbone → {(method, views): mean PSNR over objects}."""
    config = load_sweep_config("configs/sweeps/backbones.yaml")
    curves = {}
    for cell in plan(config).cells:
        path = Path(config.out_dir) / "cells" / cell.name / "evaluate" / "scores.csv"
        if path.is_file():
            values = collections.defaultdict(list)
            for row in csv.DictReader(path.open()):
                values[row["method"], int(row["views"])].append(float(row["psnr"]))
            backbone = cell.overrides["evaluate.backbone"]
            if backbone == "radiance-field":
                backbone += f" {cell.overrides[GRID]}³"
            curves[backbone] = {key: float(np.mean(v)) for key, v in values.items()}
    return curves


def main() -> None:
    bounds, curves = upper_bounds(), uniform_curves()
    for (grid, steps), (per_object, seconds) in sorted(bounds.items()):
        psnr = ", ".join(f"{name} {value:.2f}" for name, value in sorted(per_object.items()))
        print(f"{grid}³, {steps} steps: {psnr}; mean {np.mean(list(per_object.values())):.2f} dB; "
              f"{seconds:.1f} s an object")  # fmt: skip
    for backbone, curve in curves.items():
        print(backbone, {f"{method}@{views}": round(value, 2) for (method, views), value in sorted(curve.items())})
    figure = new_figure(figsize=(8, 3.2))
    left, right = figure.add_subplot(1, 2, 1), figure.add_subplot(1, 2, 2)
    for steps, style in ((300, "o-"), (1200, "s--")):
        keys = sorted(key for key in bounds if key[1] == steps)
        for name, colour in zip(sorted(bounds[keys[0]][0]) if keys else [], ("tab:blue", "tab:orange"), strict=False):
            left.plot([k[0] for k in keys], [bounds[k][0][name] for k in keys], style, color=colour,
                      label=f"{name}, {steps} steps")  # fmt: skip
    left.axhline(30, color="grey", lw=0.8, ls=":")
    left.set_xticks([64, 96, 128])
    left.set_xlabel("grid voxels per side")
    left.set_ylabel("PSNR (dB) at the 40 views")
    left.legend(fontsize=6)
    left.set_title("upper bound (all-eval) against the grid", fontsize=9)
    for backbone, curve in curves.items():
        colour = {"radiance-field 64³": "tab:green", "radiance-field 96³": "tab:red"}.get(backbone, "tab:purple")
        views = sorted(v for method, v in curve if method == "uniform")
        right.plot(views, [curve["uniform", v] for v in views], "o-", color=colour, label=f"{backbone}: uniform")
        right.axhline(curve["all-eval", 40], color=colour, ls="--", lw=1, label=f"{backbone}: all-eval (40)")
    right.set_xscale("log")
    right.minorticks_off()
    right.set_xticks([2, 5, 10, 20], ["2", "5", "10", "20"])
    right.set_xlabel("uniform views")
    right.set_ylabel("PSNR (dB), mean of 2 objects")
    right.legend(fontsize=6)
    right.set_title("uniform views per backbone", fontsize=9)
    figure.tight_layout()
    print("written:", save_figure(figure, "studies/backbones/figures/upper_bound.png"))


if __name__ == "__main__":
    main()
