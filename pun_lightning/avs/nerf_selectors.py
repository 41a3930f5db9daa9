"""Baselines that retrain a radiance field after every view: WD and ActiveNeRF (docs/PROTOCOL.md §6).

Both keep one ``RadianceField`` (``pun_lightning.avs.radiance_field``) for the run. Before each
choice it is trained on the views so far: from scratch for the first choice, then warm-started for
``iterations_per_view`` steps per added view (the incremental protocol of the paper's NeRF
baselines). Each candidate is rendered at ``candidate_px`` × ``candidate_px`` from the
environment's radius and scored; the highest score wins. The training is ``retrain_s`` of the
timing table, the candidate renders ``select_s``.

- ``wd`` (Lee et al. 2022, "Uncertainty guided policy for active robotic 3D reconstruction using
  neural radiance fields"): the entropy of each ray's weight distribution with the background's,
  H = −Σᵢ wᵢ log wᵢ − w_bg log w_bg (weights clamped at 10⁻⁶), averaged over the candidate's pixels.
- ``activenerf`` (Pan et al. 2022, "ActiveNeRF: learning where to see with uncertainty
  estimation"): the field also learns a per-sample variance βᵢ² = softplus(head) + 0.01, trained
  with the Gaussian likelihood of the pixel colour under the rendered variance β̄² = Σ wᵢ² βᵢ²; a
  candidate's score is the variance its rays would remove,
  Σ_rays Σᵢ [βᵢ² − (1/βᵢ² + wᵢ²/β̄²)⁻¹].
"""

from __future__ import annotations

import numpy as np

from pun_lightning.avs.environment import Environment
from pun_lightning.avs.radiance_field import RadianceField, RadianceFieldBackbone, RadianceFieldConfig
from pun_lightning.avs.selectors import Choice, SelectorBase
from pun_lightning.geometry import look_at_directions
from pun_lightning.timing import Stopwatch
from pun_lightning.views import Views

#: The acquisition each retraining baseline scores candidates with (a ``RadianceField.render_maps`` extra).
ACQUISITIONS = {"wd": "entropy", "activenerf": "variance_reduction"}


class RetrainingSelector(SelectorBase):
    """Retrain the field on the views so far, render the candidates, take the best score (module docstring).

    Args:
        name: ``wd`` or ``activenerf``.
        config: the radiance field's settings (those of the evaluation's backbone).
        candidate_px: image side of the candidate renders.
    """

    def __init__(self, name: str, config: RadianceFieldConfig | None = None, candidate_px: int = 16):
        if name not in ACQUISITIONS:
            raise ValueError(f"retraining baseline {name!r} is not one of {list(ACQUISITIONS)}")
        if candidate_px < 1:
            raise ValueError(f"{name}: candidate_px must be positive, got {candidate_px}")
        super().__init__(name)
        self.stopwatch = Stopwatch("inference", "select", "retrain")
        self.backbone = RadianceFieldBackbone(config, variance=name == "activenerf")
        self.candidate_px = candidate_px
        self.field: RadianceField | None = None
        self.seen: list[Views] = []

    @property
    def retrain_s(self) -> float:
        return self.stopwatch["retrain"]

    def reset(self, env: Environment, num_views: int) -> None:
        super().reset(env, num_views)
        self.field, self.seen = None, []

    def observe(self, views: Views) -> None:
        super().observe(views)
        self.seen.append(views)

    def choose(self, candidates: np.ndarray) -> Choice:
        views = Views.concatenate(self.seen)
        with self.stopwatch("retrain"):
            self.field = self.backbone.fit(views, init=self.field)
        with self.stopwatch("select"):
            scores = self.scores(candidates, views)
            index = int(np.argmax(scores))
        return Choice(candidates[index], {"score": float(scores[index]), "field_steps": self.field.steps})

    def scores(self, candidates: np.ndarray, views: Views) -> np.ndarray:
        """(C,) acquisition values of the candidate directions under the current field."""
        poses = look_at_directions(np.asarray(candidates, np.float64), self.env.radius_m)
        width = views.rgba.shape[2]
        k = np.diag([self.candidate_px / width, self.candidate_px / width, 1.0]) @ views.intrinsics
        extra = ACQUISITIONS[self.name]
        maps = self.field.render_maps(poses, k, self.candidate_px, self.candidate_px, extras=(extra,))[extra]
        per_view = maps.reshape(len(candidates), -1)
        return per_view.mean(axis=1) if extra == "entropy" else per_view.sum(axis=1)
