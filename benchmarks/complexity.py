"""The view-complexity measures of one input view's 48 anchor renders: the stack at once against each render
alone, in one run.

    python benchmarks/complexity.py [--banks data/banks/quickstart-val-verdict] [--objects 3] [--repeats 3]

``anchor_complexity`` (``data_gen.complexity_measures``) filters the K renders of one input view at once.
Two baselines: ``before``, the code as it was (the one-image functions, ``image_measures`` and
``geometry_measures``, called once per render, with all K renders composited on white for each), and
``one by one``, the same functions with the composite made once. For each of the first ``--objects``
banks, 48 of its views stand in for the 48 anchor renders: at 64 px (the quickstart's size) and
upsampled 2× to 128 px (the full protocol's size; the pixels repeat, so the work is that of a 128 px
render, not its values). Prints the best of
``--repeats`` seconds of each, the ratios, and whether all three agree to the bit.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from data_gen.complexity_measures import anchor_complexity, geometry_measures, image_measures
from pun_lightning.avs.environment import BankEnvironment
from pun_lightning.formats.banks import find_banks
from pun_lightning.formats.shards import COMPLEXITY_MEASURES
from pun_lightning.geometry import scaled_intrinsics
from pun_lightning.views import Views


def before(truth: Views) -> np.ndarray:
    """The code as it was: each render's measures alone, ``truth.on_white`` (all K) composited for each."""
    rows = []
    for index in range(len(truth)):
        values = {**image_measures(truth.on_white[index]),
                  **geometry_measures(truth.depth[index], truth.c2w[index], truth.intrinsics)}  # fmt: skip
        rows.append([values[name] for name in COMPLEXITY_MEASURES])
    return np.asarray(rows, np.float64).T


def one_by_one(truth: Views) -> np.ndarray:
    """Each render's measures alone, ``truth.on_white`` composited once."""
    on_white, rows = truth.on_white, []
    for index in range(len(truth)):
        values = {**image_measures(on_white[index]),
                  **geometry_measures(truth.depth[index], truth.c2w[index], truth.intrinsics)}  # fmt: skip
        rows.append([values[name] for name in COMPLEXITY_MEASURES])
    return np.asarray(rows, np.float64).T


def best_of(repeats: int, function, truth: Views) -> tuple[float, np.ndarray]:
    times = []
    for _ in range(repeats):
        clock = time.perf_counter()
        result = function(truth)
        times.append(time.perf_counter() - clock)
    return min(times), result


def upsampled(views: Views, factor: int) -> Views:
    width = views.rgba.shape[2]
    grow = lambda a: a.repeat(factor, axis=1).repeat(factor, axis=2)  # noqa: E731
    return Views(views.c2w, grow(views.rgba), grow(views.depth), scaled_intrinsics(views.intrinsics, width,
                                                                                    width * factor))  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--banks", default="data/banks/quickstart-val-verdict")
    parser.add_argument("--objects", type=int, default=3)
    parser.add_argument("--repeats", type=int, default=3)
    options = parser.parse_args()
    print(
        "| object | px | before s | one by one s | stacked s | before / stacked | one by one / stacked | "
        "the same to the bit |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---|")
    ratios: dict[int, list[float]] = {64: [], 128: []}
    for path in find_banks(options.banks)[: options.objects]:
        bank = BankEnvironment(path)
        views = bank.bank.views[np.linspace(0, len(bank.bank.views) - 1, 48).astype(int)]
        for factor in (1, 2):
            truth = views if factor == 1 else upsampled(views, factor)
            old_s, old = best_of(options.repeats, before, truth)
            alone_s, alone = best_of(options.repeats, one_by_one, truth)
            stacked_s, stacked = best_of(options.repeats, anchor_complexity, truth)
            px = truth.rgba.shape[2]
            ratios[px].append(old_s / stacked_s)
            same = np.array_equal(old, stacked) and np.array_equal(alone, stacked)
            print(f"| {bank.name} | {px} | {old_s:.3f} | {alone_s:.3f} | {stacked_s:.3f} | {old_s / stacked_s:.2f} | "
                  f"{alone_s / stacked_s:.2f} | {same} |", flush=True)  # fmt: skip
    print("\n" + "; ".join(f"{px} px: {np.mean(r):.2f}x faster than before (mean of {len(r)})"
                           for px, r in ratios.items()))  # fmt: skip


if __name__ == "__main__":
    main()
