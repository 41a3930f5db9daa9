"""Where each method put its views: the chosen directions of selection logs on a longitude / latitude
map, per object, and how spread out each method's first k views are.

    python studies/verdict/selection_maps.py --logs runs/avs/quickstart_protocol/num-inst/logs \\
        --methods pun uniform --first 10 --out studies/quickstart_protocol/figures/protocol_selections.png

Prints, per object and method, the mean angle from each of the first ``k`` views to its nearest other
one (larger: more spread out) and the share of them in the upper hemisphere.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from pun_lightning.avs.rollout import SelectionLog
from pun_lightning.geometry import angular_distance
from pun_lightning.plots import new_figure, save_figure


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--logs", required=True)
    parser.add_argument("--methods", nargs="+", default=["pun", "uniform"])
    parser.add_argument("--first", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="studies/quickstart_protocol/figures/protocol_selections.png")
    parser.add_argument("--max_objects", type=int, default=None, help="the first N objects only")
    options = parser.parse_args()
    logs = Path(options.logs)
    objects = sorted({path.name.split("__")[0] + "__" + path.name.split("__")[1] for path in logs.glob("*.json")})
    objects = objects[: options.max_objects]
    figure = new_figure(figsize=(3.2 * len(objects), 2.8))
    markers = dict(zip(options.methods, ("o", "s", "^", "D", "v", "P", "X"), strict=False))
    colours = dict(
        zip(
            options.methods,
            ("tab:red", "tab:blue", "tab:green", "tab:purple", "tab:orange", "tab:brown", "tab:olive"),
            strict=False,
        )
    )
    for column, name in enumerate(objects):
        axes = figure.add_subplot(1, len(objects), column + 1)
        for method in options.methods:
            path = logs / f"{name}__{method}__s{options.seed}.json"
            if not path.is_file():
                continue
            directions = np.array([step["requested"] for step in SelectionLog.load(path).steps])
            directions /= np.linalg.norm(directions, axis=1, keepdims=True)
            first = directions[: options.first]
            angles = np.degrees(angular_distance(first, first))
            np.fill_diagonal(angles, np.inf)
            print(f"{name} {method}: first {len(first)} views, mean nearest-neighbour angle "
                  f"{angles.min(axis=1).mean():.1f}°, {np.mean(first[:, 2] > 0):.0%} above the equator")  # fmt: skip
            lon = np.degrees(np.arctan2(directions[:, 1], directions[:, 0]))
            lat = np.degrees(np.arcsin(np.clip(directions[:, 2], -1, 1)))
            k = options.first
            axes.scatter(lon[:k], lat[:k], marker=markers[method], color=colours[method], s=22,
                         label=f"{method}, views 1–{k}")  # fmt: skip
            axes.scatter(lon[k:], lat[k:], marker=markers[method], facecolors="none", edgecolors=colours[method],
                         s=22, label=f"{method}, views {k + 1}–{len(lon)}")  # fmt: skip
            for index in range(min(3, len(lon))):
                axes.annotate(str(index + 1), (lon[index], lat[index]), fontsize=6, color=colours[method])
        axes.set_xlim(-180, 180)
        axes.set_ylim(-90, 90)
        axes.set_title(name.replace("__", "/"), fontsize=8)
        axes.set_xlabel("longitude (°)", fontsize=7)
        if column == 0:
            axes.set_ylabel("latitude (°)", fontsize=7)
            axes.legend(fontsize=5, loc="lower left")
        axes.tick_params(labelsize=6)
    figure.tight_layout()
    print("written:", save_figure(figure, options.out))


if __name__ == "__main__":
    main()
