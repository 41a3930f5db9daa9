"""Fresh candidates at every step (``candidates: rendered``) against a bank's own views, in one run.

    python benchmarks/rendered_candidates.py [--banks data/banks/quickstart-val-instrument] [--objects 3]
        [--methods farthest uniform-rotation] [--views 20]

For each of the first ``--objects`` banks and each method, one selection of ``--views`` views from the
bank's candidates (``BankEnvironment``) and one from fresh candidates rendered on demand
(``RenderedBankEnvironment``: only the chosen views are rendered, at the bank's samples and
``field_samples``). Prints the seconds of each selection (opening the object, rendering, choosing),
the seconds a view spent rendering, and how far the bank's candidates move a fresh
direction when it snaps to the nearest bank view (the median and the largest angle of 512 fresh
directions to their nearest bank view): what a bank costs in accuracy, against what rendering costs
in time. No field is fitted: the instrument's field fit (studies/instrument) is the scale to hold
these seconds against.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from pun_lightning.app.blender_environment import RenderedBankEnvironment
from pun_lightning.avs.environment import BankEnvironment
from pun_lightning.avs.methods import make_selector
from pun_lightning.avs.rollout import rollout
from pun_lightning.formats.banks import find_banks
from pun_lightning.geometry import sample_directions


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--banks", default="data/banks/quickstart-val-instrument")
    parser.add_argument("--objects", type=int, default=3)
    parser.add_argument("--methods", nargs="*", default=["farthest", "uniform-rotation"])
    parser.add_argument("--views", type=int, default=20)
    options = parser.parse_args()
    print("| object | method | bank s | rendered s | render s a view | snap median ° | snap max ° |")
    print("|---|---|---:|---:|---:|---:|---:|")
    extra, snaps = [], []
    for path in find_banks(options.banks)[: options.objects]:
        bank = BankEnvironment(path)
        fresh = sample_directions("area_uniform", 512, np.random.default_rng(0))
        nearest = np.degrees(np.arccos(np.clip((fresh @ bank.bank.views.directions.T).max(axis=1), -1, 1)))
        for method in options.methods:
            clock = time.perf_counter()
            rollout(bank, make_selector(method), options.views, seed=0)
            bank_s = time.perf_counter() - clock
            clock = time.perf_counter()
            rendered = RenderedBankEnvironment(path)
            try:
                rollout(rendered, make_selector(method), options.views, seed=0)
                rendered_s = time.perf_counter() - clock
                per_view = rendered.render_s / options.views
            finally:
                rendered.close()
            extra.append(rendered_s - bank_s)
            print(f"| {bank.name} | {method} | {bank_s:.2f} | {rendered_s:.2f} | {per_view:.3f} | "
                  f"{np.median(nearest):.2f} | {nearest.max():.2f} |", flush=True)  # fmt: skip
        snaps.append(nearest.max())
        views = len(bank.bank.views)
    # a bank whose largest snap is 1 degree: the spacing scales as 1 / sqrt(views)
    needed = views * (np.mean(snaps) / 1.0) ** 2
    print(
        f"\nrendered candidates add {np.mean(extra):.2f} s a selection of {options.views} views (mean of "
        f"{len(extra)}); a bank that snaps by at most 1 degree needs about {needed:,.0f} views an object "
        f"({needed / views:.0f}x the {views} of these banks, in render time and in disk)"
    )


if __name__ == "__main__":
    main()
