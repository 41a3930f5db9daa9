"""How much of a reconstruction's score the ground truth's own sampling noise takes: the ceiling at each sample count.

    python studies/backbones/ground_truth_noise.py [--objects 6] [--scores runs/avs/quickstart_rf/scores.csv]

For the first validation objects of the quickstart data config, the 40 evaluation views are rendered
with Cycles at 4, 16 and 64 samples (seed 0, as banks are) and at 256 samples (the reference). The
mean per-view PSNR of an n-sample render against the 256-sample one is what a perfect, noise-free
reconstruction would score against an n-sample ground truth: its ceiling. With ``--scores`` (an
evaluate run's scores.csv) the upper bound measured there (``all-eval``: the backbone trained on the
40 views) is printed and drawn beside it, object by object. Writes studies/backbones/figures/ground_truth_noise.png.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np

from data_gen.bank import read_data_config
from data_gen.plan import plan_chunks
from data_gen.render import BlenderRenderer
from pun_lightning.geometry import eval_c2w
from pun_lightning.plots import new_figure, save_figure

REPO = Path(__file__).resolve().parents[1]


def _psnr(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.mean(-10 * np.log10(((a - b) ** 2).reshape(len(a), -1).mean(axis=1))))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", type=int, default=6, help="validation objects, in the split's order")
    parser.add_argument("--data-config", default=str(REPO / "configs" / "data" / "quickstart.yaml"))
    parser.add_argument("--scores", default=None, help="an evaluate scores.csv with all-eval rows")
    parser.add_argument("--out", default=str(REPO / "docs" / "images" / "ground_truth_noise.png"))
    args = parser.parse_args()

    data = read_data_config(args.data_config)
    refs = [ref for chunk in plan_chunks(data) if chunk.split == "val" for ref in chunk.refs]
    refs = sorted(refs, key=lambda ref: ref.name)[: args.objects]  # the order banks are found in
    poses = eval_c2w(data.radius_m)
    counts, reference = (4, 16, 64), 256
    renderer = BlenderRenderer(data.render)
    ceilings: dict[str, dict[int, float]] = {}
    try:
        for ref in refs:
            renderer.load(ref)
            truth = renderer.render(poses, seed=0, samples=reference).on_white
            ceilings[ref.name] = {n: _psnr(renderer.render(poses, seed=0, samples=n).on_white, truth) for n in counts}
    finally:
        renderer.close()

    upper: dict[str, float] = {}
    if args.scores:
        with open(args.scores) as handle:
            upper = {row["object"]: float(row["psnr"]) for row in csv.DictReader(handle) if row["method"] == "all-eval"}
    print(f"{data.render.resolution_px} px, the 40 evaluation views, PSNR against {reference} samples (dB):")
    print("| object | " + " | ".join(f"{n} samples" for n in counts) + (" | all-eval |" if upper else " |"))
    print("|---" * (len(counts) + 1 + bool(upper)) + "|")
    for name, values in ceilings.items():
        cells = [f"{values[n]:.2f}" for n in counts]
        if upper:
            cells.append(f"{upper[name]:.2f}" if name in upper else "–")
        print(f"| {name} | " + " | ".join(cells) + " |")
    means = [float(np.mean([values[n] for values in ceilings.values()])) for n in counts]
    mean_upper = [f"{np.mean([upper[name] for name in ceilings if name in upper]):.2f}"] if upper else []
    print("| mean | " + " | ".join(f"{m:.2f}" for m in means) + (" | " + mean_upper[0] if upper else "") + " |")

    figure = new_figure(figsize=(7, 3.6))
    axis = figure.subplots()
    positions = np.arange(len(ceilings))
    for offset, n in zip((-0.2, 0.0, 0.2), counts, strict=True):
        axis.scatter(positions + offset, [values[n] for values in ceilings.values()], label=f"ceiling at {n} samples")
    if upper:
        axis.scatter(positions, [upper.get(name, np.nan) for name in ceilings], marker="x", color="black", s=60,
                     label="all-eval (radiance field, 40 views), scored at 4 samples")  # fmt: skip
    axis.set_xticks(positions, [name.split("/")[0] for name in ceilings])
    axis.set_ylabel("PSNR (dB)")
    axis.set_title("A perfect reconstruction against an n-sample ground truth")
    axis.grid(alpha=0.3)
    axis.legend(fontsize=7)
    figure.tight_layout()
    print(f"figure: {save_figure(figure, Path(args.out), dpi=120)}")


if __name__ == "__main__":
    main()
