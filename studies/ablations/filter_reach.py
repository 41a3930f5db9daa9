"""How far the ``small`` filter reaches: at each PUN step, the smallest τ at which the filter would
drop the candidate that the product aggregation picks, and the share of candidates each τ drops.

    python studies/ablations/filter_reach.py --ckpt 'runs/quickstart/**/checkpoints/last.ckpt' \\
        --banks data/banks/quickstart-val --max_objects 4 --out studies/ablations/figures/filter_reach.png

The ``small`` filter drops a candidate whose min-max normalised uncertainty is ≤ τ in any past map
(``pun_lightning.avs.policy.keep_mask``). The pick's *margin* is the lowest normalised uncertainty it
has over the past maps: every τ below the margin leaves the pick, and so the whole selection, as it is.
The rollouts are those of ``evaluate`` (the same candidates, seed and policy with the filter disabled;
the picks are the same for every τ below every margin). Prints the margins and the dropped shares, and
how often the sum of the maps (the ``add`` aggregation) would pick the product's candidate.
"""

from __future__ import annotations

import argparse
import glob

import numpy as np
import torch

from pun_lightning.app.parts import load_model_umaps
from pun_lightning.avs.environment import BankEnvironment
from pun_lightning.avs.policy import PolicyConfig, interpolate, normalised_uncertainty
from pun_lightning.avs.rollout import rollout
from pun_lightning.avs.selectors import PUNSelector
from pun_lightning.formats.banks import across_categories, find_banks
from pun_lightning.metrics import uncertainty_sign
from pun_lightning.plots import new_figure, save_figure

THRESHOLDS = (0.0, 0.05, 0.1, 0.2, 0.3, 0.5)


class RecordingPUN(PUNSelector):
    """PUN that records, at each step, every candidate's normalised uncertainty in every past map."""

    def reset(self, env, num_views):
        super().reset(env, num_views)
        self.records: list[tuple[np.ndarray, int]] = []
        self.values: list[np.ndarray] = []  # (T, C) raw interpolated values, for the aggregation check

    def choose(self, candidates):
        choice = super().choose(candidates)
        values = interpolate(torch.as_tensor(np.stack(self.anchors)), torch.stack(self.umaps),
                             torch.as_tensor(candidates, dtype=torch.float64), self.policy.radius_deg)  # fmt: skip
        normalised = normalised_uncertainty(values, self.policy.metric)
        index = int(np.flatnonzero(np.all(candidates == choice.direction, axis=1))[0])
        self.records.append((normalised.numpy(), index))
        self.values.append(values.numpy())
        return choice


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ckpt", default="runs/quickstart/**/checkpoints/last.ckpt")
    parser.add_argument("--banks", default="data/banks/quickstart-val")
    parser.add_argument("--max_objects", type=int, default=4)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="studies/ablations/figures/filter_reach.png")
    options = parser.parse_args()
    checkpoint = max(glob.glob(options.ckpt, recursive=True))
    source = load_model_umaps(checkpoint)
    selector = RecordingPUN("pun", source, PolicyConfig(metric=source.metric, filter="disable"))
    names = across_categories([path.name for path in find_banks(options.banks)])[: options.max_objects]
    margins, dropped, steps = [], {tau: [] for tau in THRESHOLDS}, []
    same_as_sum, spans = [], []  # whether the sum's pick is the product's; each step's value range
    for name in names:
        rollout(BankEnvironment(f"{options.banks}/{name}"), selector, num_views=20, seed=options.seed)
        for step, (normalised, index) in enumerate(selector.records, start=1):
            margins.append(float(normalised[:, index].min()))
            steps.append(step)
            lowest = normalised.min(axis=0)  # each candidate's lowest normalised uncertainty over past maps
            for tau in THRESHOLDS:
                dropped[tau].append(float(np.mean(lowest <= tau)))
        for values, (_, index) in zip(selector.values, selector.records, strict=True):
            sign = uncertainty_sign(source.metric)
            same_as_sum.append(int(np.argmax(sign * values.sum(axis=0))) == index)
            spans.append((float(values.min()), float(values.max())))
        picks = [float(n[:, i].min()) for n, i in selector.records]
        print(f"{name}: pick margins min {min(picks):.3f}, median {np.median(picks):.3f}")
    margins, steps = np.array(margins), np.array(steps)
    print(f"{len(margins)} steps over {len(names)} objects: the pick's margin is {margins.min():.3f} at least "
          f"(median {np.median(margins):.3f}); a τ below it changes no pick")  # fmt: skip
    for tau in THRESHOLDS:
        share = np.array(dropped[tau])
        print(f"τ = {tau:.2f}: drops {share.mean():.1%} of the candidates on average, {share[steps >= 15].mean():.1%} "
              f"at steps 15-19; picks it would drop: {int(np.sum(margins <= tau))} of {len(margins)}")  # fmt: skip
    low, high = np.min([a for a, _ in spans]), np.max([b for _, b in spans])
    print(f"the sum of the maps (add) picks the product's candidate at {np.sum(same_as_sum)} of {len(same_as_sum)} "
          f"steps; interpolated values span {low:.1f}..{high:.1f} ({source.metric})")  # fmt: skip
    figure = new_figure(figsize=(9, 3.2))
    left = figure.add_subplot(1, 2, 1)
    left.scatter(steps + np.random.default_rng(0).uniform(-0.2, 0.2, len(steps)), margins, s=10)
    for tau in THRESHOLDS[1:]:
        left.axhline(tau, color="grey", lw=0.6, ls=":")
    left.set(xlabel="step (past maps)", ylabel="pick's lowest normalised uncertainty",
             title="the pick's margin (τ lines dotted)", ylim=(0, 1.02))  # fmt: skip
    right = figure.add_subplot(1, 2, 2)
    for tau in THRESHOLDS[1:]:
        share = np.array(dropped[tau])
        right.plot(range(1, 20), [share[steps == s].mean() for s in range(1, 20)], label=f"τ = {tau}")
    right.set(xlabel="step (past maps)", ylabel="share of candidates dropped", title="what the filter drops")
    right.legend(fontsize=7)
    figure.tight_layout()
    save_figure(figure, options.out)
    print(f"wrote {options.out}")


if __name__ == "__main__":
    main()
