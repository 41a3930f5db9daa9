"""Why the upper bound can fall below 20 chosen views: per-view PSNR at the 40 evaluation views of a
field trained on those views (all-eval) and of one trained on a selection log's views, with the
visual hull and without it, and how much of the mesh's projection each evaluation mask covers.

    python studies/quickstart_protocol/hull_diagnosis.py --bank data/banks/quickstart-test/airplane__proc-0003 \\
        --log runs/avs/quickstart_protocol/num-inst/logs/airplane__proc-0003__pun__s0.json

Prints the mean PSNR of each fit and writes studies/quickstart_protocol/figures/hull_diagnosis.png.
"""

from __future__ import annotations

import argparse

import numpy as np

from pun_lightning.avs.backbones import make_backbone
from pun_lightning.avs.environment import BankEnvironment
from pun_lightning.avs.rollout import SelectionLog, replay
from pun_lightning.geometry import project
from pun_lightning.plots import new_figure, save_figure


def per_view_psnr(reconstruction, views) -> np.ndarray:
    images = reconstruction.render(views.c2w, views.intrinsics, *views.rgba.shape[1:3])
    return -10 * np.log10(((images - views.on_white) ** 2).reshape(len(images), -1).mean(axis=1))


def plot_per_view(axes, directions: np.ndarray, results: dict[str, np.ndarray], title: str, mark: int | None = None):
    """Each fit's PSNR at the evaluation views, sorted from the lower pole to the upper (``mark``: a
    view drawn as a dotted line). Returns the sort order."""
    order = np.argsort(directions[:, 2], kind="stable")
    for name, values in results.items():
        axes.plot(values[order], "o-", ms=3, label=f"{name} (mean {values.mean():.1f} dB)")
    label = "evaluation view, sorted from the lower pole to the upper"
    if mark is not None:
        axes.axvline(int(np.flatnonzero(order == mark)[0]), color="grey", lw=0.8, ls=":")
        label += f" (dotted: view {mark})"
    axes.set_xlabel(label)
    axes.set_ylabel("PSNR at the view (dB)")
    axes.set_title(title, fontsize=9)
    axes.legend(fontsize=7)
    return order


def mask_coverage(env: BankEnvironment, samples: int = 4000) -> np.ndarray:
    """(40,) the share of mesh vertices, projected into each evaluation view, that land on its mask."""
    views = env.eval_views()
    vertices, _ = env.mesh()
    points = vertices[np.random.default_rng(0).choice(len(vertices), min(samples, len(vertices)), replace=False)]
    height, width = views.rgba.shape[1:3]
    shares = []
    for index in range(len(views)):
        uv, depth = project(points, views.c2w[index], views.intrinsics)
        seen = (uv[:, 0] >= 0) & (uv[:, 0] < width) & (uv[:, 1] >= 0) & (uv[:, 1] < height) & (depth > 0)
        alpha = views.rgba[index, uv[seen, 1].astype(int), uv[seen, 0].astype(int), 3]
        shares.append(float((alpha >= 0.5).mean()))
    return np.asarray(shares)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bank", required=True)
    parser.add_argument("--log", required=True, help="a selection log of the same object (its views are fitted)")
    parser.add_argument("--resolution", type=int, default=96)
    parser.add_argument("--out", default="studies/quickstart_protocol/figures/hull_diagnosis.png")
    options = parser.parse_args()
    env = BankEnvironment(options.bank)
    views = env.eval_views()
    chosen = replay(SelectionLog.load(options.log), env)
    grid = {"resolution": options.resolution, "hull_resolution": options.resolution}
    fits = {"all-eval, hull": (views, {}), "all-eval, no hull": (views, {"hull": False}),
            f"{len(chosen)} chosen views, hull": (chosen, {})}  # fmt: skip
    results = {}
    for name, (train, settings) in fits.items():
        reconstruction = make_backbone("radiance-field", {**grid, **settings}, 2.0).fit(train)
        results[name] = per_view_psnr(reconstruction, views)
        print(f"{name}: mean PSNR {results[name].mean():.2f} dB at the 40 evaluation views")
    coverage = mask_coverage(env)
    print(f"mesh vertices on the evaluation masks: median {np.median(coverage):.2f}, min {coverage.min():.2f}")
    figure = new_figure(figsize=(8, 3))
    plot_per_view(figure.add_subplot(1, 1, 1), views.directions, results, f"{env.name}: {options.resolution}³ field")
    figure.tight_layout()
    print("written:", save_figure(figure, options.out))


if __name__ == "__main__":
    main()
