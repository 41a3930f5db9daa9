"""Statistics of benchmark rows: means over objects and seeds, paired wins and differences with bootstrap intervals.

A row is one score of one selection (``object``, ``method``, ``seed``, ``views`` and the score columns,
``pun_lightning.avs.scoring``); a pair is the rows of two methods on the same object and seed.
"""

from __future__ import annotations

from collections import defaultdict
from typing import Any

import numpy as np

from pun_lightning.avs.scoring import HIGHER_IS_BETTER


def mean_std_over_seeds(rows: list[dict[str, Any]], column: str) -> tuple[float, float]:
    """The mean over objects of each object's mean over its seeds, and the std over seeds of the per-seed
    mean over the objects that have every seed of ``rows``.

    Both are over fixed object sets, so a run whose later seeds have reached only some objects does not
    mix object sets (a per-seed mean over 3 objects beside one over 14). On rows where every object has
    every seed, the mean equals the mean over seeds of the per-seed means. The std is 0 with one seed,
    and nan when no object has every seed.
    """
    by_object: dict[str, dict[int, float]] = defaultdict(dict)
    for row in rows:
        if column in row and np.isfinite(row[column]):
            by_object[row["object"]][row["seed"]] = float(row[column])
    if not by_object:
        return float("nan"), float("nan")
    mean = float(np.mean([np.mean(list(seeds.values())) for seeds in by_object.values()]))
    seeds = sorted({seed for values in by_object.values() for seed in values})
    complete = [values for values in by_object.values() if len(values) == len(seeds)]
    if not complete:
        return mean, float("nan")
    return mean, float(np.std([np.mean([values[seed] for values in complete]) for seed in seeds]))


def win_tie_loss(pairs: list[tuple[dict, dict]], column: str) -> str:
    """``wins / ties / losses`` of the first row of each pair against the second, in ``column``'s direction."""
    sign = 1.0 if HIGHER_IS_BETTER[column] else -1.0
    differences = [sign * (a[column] - b[column]) for a, b in pairs]
    wins, ties = sum(d > 0 for d in differences), sum(d == 0 for d in differences)
    return f"{wins} / {ties} / {len(differences) - wins - ties}"


def paired_difference(pairs: list[tuple[dict, dict]], column: str, resamples: int = 10_000) -> str:
    """Mean over objects of each object's mean of (first − second) over its seeds, and its 95 % bootstrap
    interval over objects.

    Objects are resampled with all their seeds (the seeds of one object are not independent), from a
    fixed generator, so the interval is the same on every run of the same scores. The mean weighs every
    object once, as the interval does (and as ``mean_std_over_seeds`` does): where later seeds have reached
    only some objects, a mean over the pairs would weigh those objects by their seed count.
    """
    by_object: dict[str, list[float]] = defaultdict(list)
    for a, b in pairs:
        by_object[a["object"]].append(a[column] - b[column])
    mean, low, high = bootstrap_mean(np.array([np.mean(values) for values in by_object.values()]), resamples)
    digits = 2 if column == "psnr" else 4
    return f"{mean:+.{digits}f} [{low:+.{digits}f}, {high:+.{digits}f}]"


def bootstrap_mean(per_object: np.ndarray, resamples: int) -> tuple[float, float, float]:
    """The mean of one value per object and its 95 % bootstrap interval (objects resampled, a fixed generator)."""
    draws = np.random.default_rng(0).integers(0, len(per_object), (resamples, len(per_object)))
    low, high = np.percentile(per_object[draws].mean(axis=1), [2.5, 97.5])
    return float(per_object.mean()), float(low), float(high)


def per_object(rows: list[dict[str, Any]], method: str, views: int, column: str = "psnr") -> dict[str, float]:
    """Each object's mean over seeds of ``column`` for ``method`` at ``views`` (objects it ran on)."""
    values: dict[str, list[float]] = {}
    for row in rows:
        if row["method"] == method and row["views"] == views and np.isfinite(row.get(column, np.nan)):
            values.setdefault(row["object"], []).append(float(row[column]))
    return {name: float(np.mean(v)) for name, v in values.items()}


def object_difference(a: dict[str, float], b: dict[str, float], resamples: int = 10_000) -> str:
    """Mean over the objects both have of a − b, its 95 % bootstrap interval over objects, the wins and
    the object count: ``+0.12 [−0.30, +0.51], 7 of 12``."""
    common = sorted(set(a) & set(b))
    if not common:
        return "–"
    difference = np.array([a[name] - b[name] for name in common])
    mean, low, high = bootstrap_mean(difference, resamples)
    return f"{mean:+.2f} [{low:+.2f}, {high:+.2f}], {int((difference > 0).sum())} of {len(common)}"
