"""Does PUN win where its UMaps are right? UPNet's accuracy per object, against the verdict's PUN − uniform.

    python studies/verdict/umap_accuracy.py [--ckpt studies/verdict/upnet.ckpt]
        [--run runs/avs/quickstart_verdict] [--out studies/verdict/figures/verdict_umaps.png]

For every object of the model's dataset's ``test`` and ``heldout`` splits (NUM-inst and NUM-cat), the
model predicts the UMap of each of the object's rendered views, and the prediction is compared with
the view's true UMap (the dataset's labels, the model's metric): the mean over the object's maps of the
Pearson and the Spearman correlation over the anchors without anchor 0 (the input view itself, always
the most certain: ``pearson_per_map_no_input``), and the RMSE over all anchors. With ``--run`` (the
verdict's folder, its suites' cells or scores.csv), each object's PUN − uniform at 20 views (mean over
the seeds both ran) and, where the oracle ran, PUN-oracle − PUN, are set against that accuracy:
Pearson r over objects, printed, and drawn to ``--out``. The objects and the model are the verdict's;
nothing is fitted here.
"""

from __future__ import annotations

import argparse
import inspect
from pathlib import Path

import numpy as np
import torch
from report import read_rows

from pun_lightning.app.parts import load_model_umaps, resolve_checkpoint
from pun_lightning.avs.statistics import per_object
from pun_lightning.formats.shards import object_of_sample_key
from pun_lightning.plots import new_figure, save_figure
from pun_lightning.training import NUMDataModule
from pun_lightning.training.upnet import PerMapCorrelation

#: The verdict's suite of each split of the model's dataset.
SUITES = {"test": "num-inst", "heldout": "num-cat"}
VIEWS = 20


def object_accuracy(ckpt: str) -> dict[str, dict[str, float]]:
    """Per object of the test splits (``category/instance``, as the verdict names it): ``pearson`` and
    ``spearman`` (mean over its maps, anchor 0 left out), ``rmse`` (all anchors), ``maps`` and ``split``."""
    umaps = load_model_umaps(ckpt)
    accepted = inspect.signature(NUMDataModule).parameters
    settings = {key: value for key, value in umaps.data_hparams.items() if key in accepted}
    data = NUMDataModule(**{**settings, "num_workers": 0})
    maps: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    split_of: dict[str, str] = {}
    for split, loader in zip(data.test_splits, data.test_dataloader(), strict=True):
        for batch in loader:
            batch = data.on_after_batch_transfer(batch, 0)
            with torch.no_grad():
                predicted = umaps.model(batch["image"]).numpy()
            for key, prediction, target in zip(batch["key"], predicted, batch["target"].numpy(), strict=True):
                name = object_of_sample_key(key).replace("__", "/", 1)
                maps.setdefault(name, []).append((prediction, target))
                split_of[name] = split
    result = {}
    for name, pairs in maps.items():
        predicted = torch.from_numpy(np.stack([p for p, _ in pairs]))
        target = torch.from_numpy(np.stack([t for _, t in pairs]))
        values = {"rmse": float((predicted - target).square().mean().sqrt())}
        for kind in ("pearson", "spearman"):  # the model's own test metrics, on this object's maps alone
            metric = PerMapCorrelation(kind, skip_input_anchor=True)
            metric.update(predicted, target)
            values[kind] = float(metric.compute())
        result[name] = {**values, "maps": len(pairs), "split": split_of[name]}
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--ckpt",
        default="studies/verdict/upnet.ckpt",
        help="the verdict's model (a glob: the newest match)",
    )
    parser.add_argument("--run", type=Path, default=Path("runs/avs/quickstart_verdict"))
    parser.add_argument("--out", type=Path, default=None, help="draw accuracy against PUN − uniform here")
    options = parser.parse_args()
    ckpt = resolve_checkpoint(options.ckpt)
    accuracy = object_accuracy(ckpt)
    print(f"{ckpt}: {len(accuracy)} objects\n")
    print("| object | split | maps | Pearson per map, without anchor 0 | Spearman, the same | RMSE |")
    print("|---|---|---:|---:|---:|---:|")
    for name, values in sorted(accuracy.items(), key=lambda item: (item[1]["split"], item[0])):
        cells = [f"{values[key]:.2f}" for key in ("pearson", "spearman", "rmse")]
        print(f"| {name} | {values['split']} | {values['maps']} | " + " | ".join(cells) + " |")
    figure = new_figure(figsize=(9.0, 3.8)) if options.out is not None else None
    for column, (label, measure) in enumerate((("PUN − uniform", None), ("PUN-oracle − PUN", "pun-oracle"))):
        x, y, suites = [], [], []
        for suite in SUITES.values():
            folder = options.run / suite
            if not folder.is_dir():
                continue
            rows = read_rows(folder)
            pun = per_object(rows, "pun", VIEWS)
            other = per_object(rows, measure or "uniform", VIEWS)
            for name in sorted(set(pun) & set(other) & set(accuracy)):
                x.append(accuracy[name]["pearson"])
                y.append(other[name] - pun[name] if measure else pun[name] - other[name])
                suites.append(suite)
        if len(x) < 3:
            print(f"\n{label}: {len(x)} objects with both; nothing to correlate")
            continue
        r = float(np.corrcoef(x, y)[0, 1])
        print(
            f"\n{label} at {VIEWS} views against the per-map Pearson (without anchor 0): r {r:+.2f}, {len(x)} objects"
        )
        if figure is not None:
            axes = figure.add_subplot(1, 2, column + 1)
            for suite, marker in zip(SUITES.values(), "os", strict=True):
                chosen = [i for i, s in enumerate(suites) if s == suite]
                axes.scatter([x[i] for i in chosen], [y[i] for i in chosen], marker=marker, s=16, label=suite)
            axes.axhline(0.0, color="grey", linewidth=0.8)
            axes.set_xlabel("UPNet's per-map Pearson on the object's views (without anchor 0)", fontsize=8)
            axes.set_ylabel(f"{label}, PSNR@{VIEWS} (dB)")
            axes.set_title(f"{label}: r {r:+.2f} over {len(x)} objects", fontsize=9)
            axes.grid(alpha=0.3)
            axes.legend(fontsize=7)
    if figure is not None:
        figure.tight_layout()
        print("written:", save_figure(figure, options.out, dpi=120))


if __name__ == "__main__":
    main()
