"""Plots of uncertainty maps on the sphere (docs figures, the UMap callback).

A UMap is drawn on polar axes in the world's spherical coordinates (PROTOCOL §1): the angle is the
azimuth φ, the radius the polar angle θ from +Z (the north pole at the centre, the south pole on the
rim). Each anchor is a dot coloured by its value.

Figures are ``matplotlib.figure.Figure`` objects made without pyplot, so no backend is chosen and no
global state changes: ``save_figure`` writes one to a file (the Agg canvas, no display needed).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from pun_lightning.geometry import cartesian_to_spherical
from pun_lightning.metrics import HIGHER_IS_CERTAIN, UNITS


def new_figure(**options) -> Figure:
    """A figure that belongs to no pyplot window (``Figure(**options)``)."""
    return Figure(**options)


def save_figure(figure: Figure, path: str | Path, dpi: int = 100) -> Path:
    """Write ``figure`` to ``path`` (the format follows the suffix) through a temporary file and a rename,
    so a figure is never left half-written and a link at ``path`` is replaced, not written through."""
    import os

    path = Path(path)
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    figure.savefig(tmp, dpi=dpi, format=path.suffix.lstrip(".") or None)
    os.replace(tmp, path)
    return path


def plot_umap(axes, directions: np.ndarray, values: np.ndarray, metric: str, title: str = "", vmin=None, vmax=None):
    """Draw one UMap on polar ``axes``.

    Args:
        directions: (K, 3) anchor directions (world frame).
        values: (K,) raw metric values.
        metric: metric name (its direction picks the colour map: uncertain anchors are always dark).

    Returns:
        The scatter artist (for a colour bar).
    """
    _, theta, phi = cartesian_to_spherical(directions)
    colormap = "viridis" if HIGHER_IS_CERTAIN[metric] else "viridis_r"
    scatter = axes.scatter(phi, np.degrees(theta), c=values, cmap=colormap, s=60, vmin=vmin, vmax=vmax, edgecolors="k")
    axes.set_ylim(0, 180)
    axes.set_yticks([45, 90, 135])
    axes.set_yticklabels(["45°", "θ 90°", "135°"], fontsize=7)
    axes.tick_params(axis="x", labelsize=7)
    axes.set_title(title or f"{metric} {UNITS[metric]}".strip(), fontsize=9)
    return scatter


def umap_comparison_figure(
    directions: np.ndarray, predicted: np.ndarray, target: np.ndarray, metric: str, title: str = ""
):
    """A figure with the ground-truth and predicted UMap side by side on one colour scale."""
    figure = new_figure(figsize=(6.4, 3.2))
    axes = figure.subplots(1, 2, subplot_kw={"projection": "polar"})
    low, high = float(min(predicted.min(), target.min())), float(max(predicted.max(), target.max()))
    plot_umap(axes[0], directions, target, metric, "ground truth", low, high)
    scatter = plot_umap(axes[1], directions, predicted, metric, "predicted", low, high)
    figure.colorbar(scatter, ax=axes, shrink=0.8, label=f"{metric} {UNITS[metric]}".strip())
    if title:
        figure.suptitle(title, fontsize=10)
    return figure


def selection_figure(selections: dict[str, np.ndarray], title: str = ""):
    """Chosen view directions per method on an azimuth/elevation map, numbered in selection order.

    Args:
        selections: ``{method: (N, 3) directions}``.
    """
    figure = new_figure(figsize=(3.4 * len(selections), 2.2))
    axes = figure.subplots(1, len(selections), squeeze=False)
    for axis, (method, directions) in zip(axes[0], selections.items(), strict=True):
        directions = np.asarray(directions, np.float64)
        azimuth = np.degrees(np.arctan2(directions[:, 1], directions[:, 0]))
        elevation = np.degrees(np.arcsin(np.clip(directions[:, 2], -1.0, 1.0)))
        axis.scatter(azimuth, elevation, c=np.arange(len(directions)), cmap="viridis", s=18)
        for order, (x, y) in enumerate(zip(azimuth, elevation, strict=True)):
            axis.annotate(str(order), (x, y), fontsize=5, xytext=(2, 2), textcoords="offset points")
        axis.set_xlim(-180, 180)
        axis.set_ylim(-90, 90)
        axis.set_title(method, fontsize=8)
        axis.set_xlabel("azimuth °", fontsize=7)
        axis.tick_params(labelsize=6)
    axes[0][0].set_ylabel("elevation °", fontsize=7)
    if title:
        figure.suptitle(title, fontsize=8)
    figure.tight_layout()
    return figure
