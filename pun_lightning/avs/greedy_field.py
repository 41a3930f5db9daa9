"""``greedy-field``: greedy selection with the true field, the headroom of any sequential policy.

At each step it takes the first ``candidates`` of the step's candidates (a random draw, the one every
method sees), fits the evaluation's radiance field from scratch on the views so far plus each of
them in turn, and adds the one whose field scores the highest PSNR (the mean over the evaluation
views of per-view PSNR, the tables' ``psnr``) at the environment's evaluation views. It reads the
ground truth that every other method is scored on, so it is an upper bound, not a method: what a
policy choosing one view at a time from the same candidates could reach at best, at each step,
with this field. Its own set is scored like any other; the held-out grid (``holdout_views``) says
how much of its lead is fitting the 40 reference poses themselves.

It costs ``candidates`` field fits a step (``retrain_s``): at the instrument's field (600 steps,
studies/instrument) about 8 × 19 fits for 20 views, some minutes an object on a CPU.
"""

from __future__ import annotations

import numpy as np

from pun_lightning.avs.environment import Environment
from pun_lightning.avs.radiance_field import RadianceFieldBackbone, RadianceFieldConfig
from pun_lightning.avs.selectors import Choice, SelectorBase
from pun_lightning.timing import Stopwatch
from pun_lightning.views import Views

#: Candidates tried at each step: the first this many of the step's draw.
GREEDY_CANDIDATES = 8


def mean_psnr(images: np.ndarray, truth: np.ndarray) -> float:
    """The mean over views of per-view PSNR (dB) of (N, H, W, 3) images in [0, 1] against ``truth``."""
    mse = ((np.clip(images, 0, 1) - truth) ** 2).reshape(len(images), -1).mean(axis=1)
    return float(np.mean(-10 * np.log10(np.maximum(mse, 1e-10))))


class GreedyFieldSelector(SelectorBase):
    """The candidate whose field, fitted with it, is best at the evaluation views (module docstring).

    Args:
        name: the registered name (logs).
        config: the radiance field's settings (the evaluation's backbone; its box at the object's scale).
        candidates: how many of each step's candidates are tried.
    """

    def __init__(self, name: str, config: RadianceFieldConfig | None = None, candidates: int = GREEDY_CANDIDATES):
        if candidates < 1:
            raise ValueError(f"{name}: candidates must be at least 1, got {candidates}")
        super().__init__(name)
        self.stopwatch = Stopwatch("inference", "select", "retrain")
        self.backbone = RadianceFieldBackbone(config)
        self.candidates = candidates
        self.seen: list[Views] = []

    @property
    def retrain_s(self) -> float:
        return self.stopwatch["retrain"]

    def reset(self, env: Environment, num_views: int) -> None:
        super().reset(env, num_views)
        self.seen = []

    def observe(self, views: Views) -> None:
        super().observe(views)
        self.seen.append(views)

    def choose(self, candidates: np.ndarray) -> Choice:
        tried = np.asarray(candidates)[: self.candidates]
        observed = self.env.observe(tried)  # the environment's render time, as any observation
        truth = self.env.eval_views()
        height, width = truth.rgba.shape[1:3]
        scores = []
        for index in range(len(tried)):
            views = Views.concatenate([*self.seen, observed[np.array([index])]])
            with self.stopwatch("retrain"):
                field = self.backbone.fit(views)
            with self.stopwatch("select"):
                images = field.render(truth.c2w, truth.intrinsics, height, width)
                scores.append(mean_psnr(images, truth.on_white))
        best = int(np.argmax(scores))
        info = {"field_psnr": scores[best], "tried": len(tried), "field_psnr_spread": float(np.ptp(scores))}
        return Choice(tried[best], info, views=observed[np.array([best])])
