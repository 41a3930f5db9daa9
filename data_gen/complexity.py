"""``python -m data_gen complexity <dataset>``: how a view's complexity relates to its UMap labels.

The paper's supplement relates the image and geometry complexity of each anchor's true render to
its UMap value, with these correlations with PSNR (``PAPER_PSNR_CORRELATION``): depth-gradient
variance −0.36, edge density −0.35, colour gradient −0.60, colour entropy −0.50, Laplacian energy
−0.56. The official NUM release stores the six measures per anchor (``*_complexity.json``, imported
as the samples' ``complexity`` member: ``pun_lightning.formats.shards``); the reference code only
reads them (``08-vit-train/regress_dataset.py`` L61-67: it skips the views that have none) and
computes none, so their definitions are the release's.

For every measure present, and for the angle between the input view and the anchor (a seventh
measure that every dataset has: anchor 0 is the input view, PROTOCOL §1), against every UMap
metric of the dataset at its first nside: Pearson and Spearman over all (sample, anchor) pairs
(pooled) and the mean of the per-map coefficients (within maps; a map with a constant measure or
label is left out). The measures are read from the samples that have them; the angle from the same
samples when the dataset has measures, from all samples otherwise. Prints a table beside the
paper's numbers, writes ``complexity.csv`` and ``complexity.png`` (each measure against PSNR) to
``--out``.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from pun_lightning.formats import shards
from pun_lightning.geometry import angular_distance, canonical_anchors

#: The supplement's correlations of each measure with the UMap PSNR (its normal roughness has none).
PAPER_PSNR_CORRELATION = {
    "depth_grad_var": -0.36,
    "edge_density": -0.35,
    "color_grad": -0.60,
    "color_entropy": -0.50,
    "laplacian_energy": -0.56,
}
ANGLE = "angle_from_input"
COLUMNS = ("measure", "metric", "samples", "pearson_pooled", "spearman_pooled", "pearson_within", "spearman_within",
           "paper_psnr")  # fmt: skip


def read_dataset(root: str | Path) -> dict[str, Any]:
    """Every sample's UMaps (metric → (N, K)), complexity ((N, 6, K), NaN where a sample has none) and
    the nside, from a dataset folder's manifest and shards."""
    root = Path(root)
    manifest = shards.read_manifest(root)
    nside, metrics = manifest["nsides"][0], manifest["metrics"]
    anchors = 12 * nside * nside
    labels: dict[str, list[np.ndarray]] = {metric: [] for metric in metrics}
    complexity: list[np.ndarray] = []
    for shard, entry in sorted(manifest["shards"].items()):
        path = root / shard
        shards.check_shard(path, entry, root / shards.MANIFEST_FILE)  # as every reader: size and SHA-256
        for base, sample in shards.tar_samples(path):
            where = f"{path} sample {base}"
            for metric in metrics:
                key = shards.umap_key(metric, nside)
                if key not in sample:
                    raise shards.DatasetError(f"{where}: key {key!r} is missing")
                labels[metric].append(shards.decode_umap(sample[key], where, key, anchors).astype(np.float64))
            key = shards.complexity_key(nside)
            values = shards.decode_npy(sample[key]) if key in sample else None
            if values is not None and values.shape != (len(shards.COMPLEXITY_MEASURES), anchors):
                raise shards.DatasetError(f"{where}: key {key!r} has shape {values.shape}")
            if values is not None and not np.isfinite(values).all():  # NaN marks "no complexity": never a value
                raise shards.DatasetError(f"{where}: key {key!r} has {int((~np.isfinite(values)).sum())} non-finite "
                                          "values (python -m data_gen verify names every bad sample)")  # fmt: skip
            complexity.append(
                values if values is not None else np.full((len(shards.COMPLEXITY_MEASURES), anchors), np.nan)
            )
    return {"nside": nside, "labels": {m: np.stack(v) for m, v in labels.items()}, "complexity": np.stack(complexity)}


def angle_from_input(nside: int) -> np.ndarray:
    """(K,) degrees between the input view (anchor 0) and each anchor."""
    anchors = canonical_anchors(nside)
    return np.degrees(angular_distance(anchors[:1], anchors)[0])


def correlations(measure: np.ndarray, label: np.ndarray) -> dict[str, float]:
    """Pearson and Spearman of (N, K) ``measure`` against (N, K) ``label``: pooled over every entry, and
    the mean over the N maps of each map's coefficient (maps constant in either are left out)."""
    out = {
        "pearson_pooled": float(stats.pearsonr(measure.ravel(), label.ravel()).statistic),
        "spearman_pooled": float(stats.spearmanr(measure.ravel(), label.ravel()).statistic),
    }
    varying = (np.ptp(measure, axis=1) > 0) & (np.ptp(label, axis=1) > 0)
    for name, function in (("pearson_within", stats.pearsonr), ("spearman_within", stats.spearmanr)):
        values = [function(m, y).statistic for m, y in zip(measure[varying], label[varying], strict=True)]
        out[name] = float(np.mean(values)) if values else float("nan")
    return out


def measures(data: dict[str, Any]) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """The samples analysed (those with the member, or all when none has it) and each measure's
    (n, K) values on them: the six where present, and the angle from the input view."""
    complexity = data["complexity"]
    has = ~np.isnan(complexity).any(axis=(1, 2))
    subset = has if has.any() else np.ones(len(has), dtype=bool)
    values = (
        {name: complexity[subset, index] for index, name in enumerate(shards.COMPLEXITY_MEASURES)} if has.any() else {}
    )
    values[ANGLE] = np.broadcast_to(angle_from_input(data["nside"]), (int(subset.sum()), complexity.shape[2]))
    return subset, values


def analyse(data: dict[str, Any]) -> list[dict[str, Any]]:
    """The table's rows (``COLUMNS``), one per measure and UMap metric, of ``read_dataset``'s data."""
    subset, values_of = measures(data)
    rows = []
    for name, values in values_of.items():
        for metric, labels in data["labels"].items():
            rows.append({"measure": name, "metric": metric, "samples": int(subset.sum()),
                         **correlations(np.asarray(values, np.float64), labels[subset]),
                         "paper_psnr": PAPER_PSNR_CORRELATION.get(name) if metric == "psnr" else None})  # fmt: skip
    return rows


def table_md(rows: list[dict[str, Any]]) -> str:
    header = ("| measure | metric | samples | Pearson (pooled) | Spearman (pooled) | Pearson (within maps) | "
              "Spearman (within maps) | paper (PSNR) |")  # fmt: skip
    lines = [header, "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for row in rows:
        paper = "" if row["paper_psnr"] is None else f"{row['paper_psnr']:+.2f}"
        lines.append(f"| {row['measure']} | {row['metric']} | {row['samples']} | {row['pearson_pooled']:+.2f} | "
                     f"{row['spearman_pooled']:+.2f} | {row['pearson_within']:+.2f} | {row['spearman_within']:+.2f} | "
                     f"{paper} |")  # fmt: skip
    return "\n".join(lines)


def write_outputs(name: str, data: dict[str, Any], rows: list[dict[str, Any]], out: str | Path) -> list[Path]:
    """``complexity.csv`` (the rows) and ``complexity.png`` (each measure against the UMap PSNR, or
    the first metric without one) in ``out``."""
    from pun_lightning.plots import new_figure, save_figure

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    table = out / "complexity.csv"
    with table.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    subset, values_of = measures(data)
    names = list(values_of)
    columns = min(4, len(names))
    rows_ = -(-len(names) // columns)
    figure = new_figure(figsize=(3.4 * columns, 3.0 * rows_), layout="tight")
    axes = figure.subplots(rows_, columns, squeeze=False)
    metric = "psnr" if "psnr" in data["labels"] else next(iter(data["labels"]))
    psnr = data["labels"][metric]
    for axis in axes.ravel()[len(names) :]:
        axis.set_visible(False)
    for axis, measure in zip(axes.ravel(), names, strict=False):
        axis.scatter(values_of[measure].ravel(), psnr[subset].ravel(), s=3, alpha=0.4)
        if measure == "depth_grad_var":
            axis.set_xscale("log")
        axis.set_xlabel(measure + (" (degrees)" if measure == ANGLE else ""))
        axis.set_ylabel(f"UMap {metric}")
        axis.grid(alpha=0.3)
    figure.suptitle(f"{name}: each anchor's measure against its UMap {metric} ({int(subset.sum())} maps)")
    return [table, save_figure(figure, out / "complexity.png", dpi=110)]
