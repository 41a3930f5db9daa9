"""Baselines that retrain a radiance field after every view: WD, ActiveNeRF and NVF (docs/PROTOCOL.md §5).

Each keeps one ``RadianceField`` (``pun_lightning.avs.radiance_field``) for the run. Before each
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
- ``nvf`` (Xue et al. CVPR 2024, "Neural visibility field for uncertainty-driven active mapping"): the
  visibility V(x) = 1 − Πₖ (1 − Tₖ(x)) of the field from the training cameras k that have x in
  their image (``visibility_grid``, on a coarse grid of cells), and each candidate ray's entropy
  bound of the Gaussian mixture that NVF makes of it (``nvf_ray_entropy``), averaged over the
  candidate's pixels. The per-sample colour variance is the learned part of ActiveNeRF's β² channel
  (β² − 0.01, trained with ActiveNeRF's loss; the reference trains a variance head by the mixture's
  likelihood), floored at NVF's 10⁻⁴. docs/PROTOCOL.md §5 has the equations and where this follows
  the reference's code rather than the paper.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Literal, get_args

import numpy as np
import torch
import torch.nn.functional as F

from pun_lightning.avs.environment import Environment
from pun_lightning.avs.radiance_field import (
    BETA_MIN,
    RadianceField,
    RadianceFieldBackbone,
    RadianceFieldConfig,
    exclusive_segment_cumsum,
    voxel_centres,
)
from pun_lightning.avs.selectors import Choice, SelectorBase
from pun_lightning.geometry import camera_rays_torch, look_at_directions, project_torch
from pun_lightning.timing import Stopwatch
from pun_lightning.views import Views

#: What a retraining baseline scores candidates with (a ``RadianceField.render_rays`` extra): WD's
#: entropy, ActiveNeRF's variance reduction, NVF's entropy (the method registry names each method's).
Acquisition = Literal["entropy", "variance_reduction", "nvf_entropy"]
#: The acquisitions whose field learns ActiveNeRF's per-sample variance β².
_WITH_VARIANCE = ("variance_reduction", "nvf_entropy")


@dataclasses.dataclass(frozen=True)
class NVFConfig:
    """NVF's constants, as its code sets them (``nvf/uncertainty/entropy_renderers.py``
    ``VisibilityEntropyRenderer``, ``config.py``).

    Args:
        beta: how far an unseen sample keeps its own opacity (α' below).
        density_factor / sigma_un: the opacity 1 − e^(−density_factor·σ_un) that every unseen sample gets.
        var_un / var_bg: the colour variance of the "unknown" and background components.
        var_min: the floor of a sample's colour variance.
        d0: the distance below which the entropy is scaled down, (d / d0)², d the expected distance
            (``config.py``: 1.0, the reference's scenes' scale; the objects here are ≥ 1.7 from every camera).
        visibility_resolution: cells a side of the grid that V is computed on, over the scene box.
    """

    beta: float = 0.95
    density_factor: float = 0.01
    sigma_un: float = 1.0
    var_un: float = 1.0
    var_bg: float = 1e-4
    var_min: float = 1e-4
    d0: float = 1.0
    visibility_resolution: int = 32


class RetrainingSelector(SelectorBase):
    """Retrain the field on the views so far, render the candidates, take the best score (module docstring).

    Args:
        name: the method's registered name (logs and errors).
        acquisition: what candidates are scored with (``Acquisition``).
        config: the radiance field's settings (those of the evaluation's backbone).
        candidate_px: image side of the candidate renders.
        nvf: NVF's constants (``nvf`` only).
    """

    def __init__(
        self,
        name: str,
        acquisition: Acquisition,
        config: RadianceFieldConfig | None = None,
        candidate_px: int = 16,
        nvf: NVFConfig | None = None,
    ):
        if acquisition not in get_args(Acquisition):
            raise ValueError(f"{name}: acquisition {acquisition!r} is not one of {list(get_args(Acquisition))}")
        if candidate_px < 1:
            raise ValueError(f"{name}: candidate_px must be positive, got {candidate_px}")
        super().__init__(name)
        self.stopwatch = Stopwatch("inference", "select", "retrain")
        self.acquisition = acquisition
        self.backbone = RadianceFieldBackbone(config, variance=acquisition in _WITH_VARIANCE)
        self.candidate_px = candidate_px
        self.nvf = nvf or NVFConfig()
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
            if not np.isfinite(scores).all():  # argmax would take the first NaN, silently
                bad = int((~np.isfinite(scores)).sum())
                raise ValueError(
                    f"{self.name}: {bad} of {len(scores)} candidate scores are not finite after {len(views)} views"
                )
            index = int(np.argmax(scores))
        return Choice(candidates[index], {"score": float(scores[index]), "field_steps": self.field.steps})

    def scores(self, candidates: np.ndarray, views: Views) -> np.ndarray:
        """(C,) acquisition values of the candidate directions under the current field."""
        poses = look_at_directions(np.asarray(candidates, np.float64), self.env.radius_m)
        width = views.rgba.shape[2]
        k = np.diag([self.candidate_px / width, self.candidate_px / width, 1.0]) @ views.intrinsics
        extra = self.acquisition
        if extra == "nvf_entropy":
            return self._nvf_scores(poses, k)
        maps = self.field.render_maps(poses, k, self.candidate_px, self.candidate_px, extras=(extra,))[extra]
        per_view = maps.reshape(len(candidates), -1)
        return per_view.mean(axis=1) if extra == "entropy" else per_view.sum(axis=1)

    @torch.no_grad()
    def _nvf_scores(self, poses: np.ndarray, intrinsics: np.ndarray) -> np.ndarray:
        """(C,) NVF's entropy bound averaged over each candidate's pixels."""
        field, device = self.field, self.field.device
        visibility = visibility_grid(field, self.nvf.visibility_resolution)
        c2w = torch.as_tensor(poses, dtype=torch.float32, device=device)
        k = torch.as_tensor(intrinsics, dtype=torch.float32, device=device)
        origins, directions, _ = camera_rays_torch(c2w, k, self.candidate_px, self.candidate_px)
        entropy = []
        for start in range(0, len(origins), field.config.render_batch):
            chunk = slice(start, start + field.config.render_batch)
            out = field.render_rays(origins[chunk], directions[chunk], extras=("samples", "variance"))
            v = sample_visibility(visibility, out["points"], field.config.half_side)
            # the learned part of β², without ActiveNeRF's floor: NVF's own floor is var_min (10⁻⁴)
            variance = out["beta2"] - BETA_MIN
            entropy.append(
                nvf_ray_entropy(out["alpha"], v, variance, out["t"], out["ray"], len(origins[chunk]), self.nvf)
            )
        return torch.cat(entropy).reshape(len(poses), -1).mean(dim=1).cpu().numpy()


@torch.no_grad()
def visibility_grid(field: RadianceField, resolution: int) -> torch.Tensor:
    """(r, r, r) NVF's visibility V = 1 − Πₖ (1 − Tₖ) of the cells of an r³ grid over the scene box,
    indexed [z, y, x]: only the cameras that have the cell's centre in their image count
    (``nvf/visibility/visibility.py`` ``get_visibility``), and Tₖ is the field's transmittance from
    camera k to the cell's point nearest it, the centre moved half a cell diagonal towards the camera.
    A cell is seen where any of it is: a cell that the surface cuts is then seen from the side that
    sees the surface, and the trilinear lookup of V at a surface sample gives 1 there, not a blend
    with the cells behind it. The cells outside the field's hull are 1: the hull is what some view
    saw as background, so a camera sees through it."""
    device, views = field.device, field.views
    half = field.config.half_side
    points = voxel_centres(resolution, half, device)  # [z, y, x] order, as the grid returned
    half_diagonal = math.sqrt(3.0) * half / resolution
    if field.hull is None:
        inside = torch.ones(len(points), dtype=torch.bool, device=device)
    else:  # a cell is in when any hull voxel in it is: the hull, pooled to the cells
        inside = (F.adaptive_max_pool3d(field.hull[None, None].float(), resolution)[0, 0] > 0).reshape(-1)
    height, width = views.rgba.shape[1:3]
    c2w = torch.as_tensor(views.c2w, dtype=torch.float32, device=device)
    k = torch.as_tensor(views.intrinsics, dtype=torch.float32, device=device)
    unseen = torch.ones(len(points), device=device)  # Πₖ (1 − Tₖ)
    for index in range(len(views)):
        uv, depth = project_torch(points, c2w[index : index + 1], k)
        u, v = uv[0].unbind(-1)
        seen = inside & (depth[0] > 1e-6) & (u >= 0) & (u < width) & (v >= 0) & (v < height)
        if seen.any():
            origins = c2w[index, :3, 3].expand(int(seen.sum()), 3)
            towards = origins - points[seen]
            nearest = points[seen] + towards / towards.norm(dim=-1, keepdim=True) * half_diagonal
            unseen[seen] *= 1.0 - field.transmittance(origins, nearest)
    unseen[~inside] = 0.0
    return (1.0 - unseen).reshape(resolution, resolution, resolution)


def sample_visibility(grid: torch.Tensor, points: torch.Tensor, half: float) -> torch.Tensor:
    """(M,) trilinear values of a ``visibility_grid`` (cells over [−half, half]³) at (M, 3) world points;
    1 outside the box (the reference's field: visible outside its box)."""
    if len(points) == 0:
        return points.new_zeros(0)
    normalised = (points / half).view(1, -1, 1, 1, 3)
    values = F.grid_sample(grid[None, None], normalised, mode="bilinear", padding_mode="border", align_corners=False)
    inside = (points.abs() <= half).all(dim=-1)
    # clamped: the interpolation rounds 1 to 1 + 10⁻⁷, and a negative unknown weight has no logarithm
    return torch.where(inside, values.view(-1).clamp(0.0, 1.0), torch.ones_like(values.view(-1)))


def nvf_ray_entropy(
    alpha: torch.Tensor,
    visibility: torch.Tensor,
    variance: torch.Tensor,
    t: torch.Tensor,
    ray: torch.Tensor,
    rays: int,
    config: NVFConfig,
) -> torch.Tensor:
    """(R,) NVF's entropy of each ray from its packed (M,) samples (ascending ``ray``): opacity ``alpha``,
    visibility, colour variance (each channel's) and distance ``t``, as the reference's
    ``VisibilityEntropyRenderer.forward`` computes it (docs/PROTOCOL.md §5 has the sources):

    - α'ᵢ = [Vᵢ + β(1 − Vᵢ)] αᵢ + (1 − β)(1 − Vᵢ)(1 − e^(−0.01 σ_un)), composited to weights w'ᵢ;
    - the mixture: the samples (weight w'ᵢVᵢ, variance max(βᵢ², var_min) a channel), the background
      (clip(1 − Σ w'ᵢ, 0, 1), var_bg) and the unknown (Σ w'ᵢ(1 − Vᵢ), var_un);
    - its entropy bound (Huber et al. 2008), as the code writes it: Σ_c w_c [−log(w_c + 10⁻⁹) +
      Σ_d log(var_c + 10⁻⁹) + (3/2) log 2πe] (the code sums the log variances without the ½ of a
      Gaussian's entropy);
    - scaled towards its floor H₀ = ½ (3 log 2πe + 3 log var_bg) by min(1, d/d0)², d the expected
      distance under w', and clipped at H₀.
    """
    if len(visibility) and not (visibility.min() >= 0 and visibility.max() <= 1):  # NaN fails both
        raise ValueError("nvf_ray_entropy: the visibility must lie in [0, 1]")
    zeros = torch.zeros(rays, dtype=alpha.dtype, device=alpha.device)
    unknown_opacity = 1.0 - math.exp(-config.density_factor * config.sigma_un)
    unknown_alpha = (1.0 - config.beta) * (1.0 - visibility) * unknown_opacity
    equivalent = ((visibility + config.beta * (1.0 - visibility)) * alpha + unknown_alpha).clamp(0.0, 1.0 - 1e-7)
    optical = -torch.log1p(-equivalent)
    weights = torch.exp(-exclusive_segment_cumsum(optical, ray, rays)) * equivalent
    total = zeros.index_add(0, ray, weights)
    background = (1.0 - total).clamp(0.0, 1.0)
    unknown = zeros.index_add(0, ray, weights * (1.0 - visibility))
    log_2pie = 1.5 * math.log(2 * math.pi * math.e)

    def term(weight: torch.Tensor, var: torch.Tensor | float) -> torch.Tensor:
        log_var = 3.0 * torch.log(torch.as_tensor(var, dtype=weight.dtype, device=weight.device) + 1e-9)
        return weight * (-torch.log(weight + 1e-9) + log_var + log_2pie)

    samples = term(weights * visibility, variance.clamp_min(config.var_min))
    entropy = zeros.index_add(0, ray, samples) + term(background, config.var_bg) + term(unknown, config.var_un)
    floor = nvf_entropy_floor(config)
    if config.d0 > 0:
        depth = zeros.index_add(0, ray, weights * t) / (total + 1e-10)
        factor = (depth / config.d0).clamp(0.0, 1.0) ** 2
        entropy = (entropy - floor) * factor + floor
    return entropy.clamp_min(floor)


def nvf_entropy_floor(config: NVFConfig) -> float:
    """NVF's lowest entropy: a Gaussian of the background's variance, ½ (3 log 2πe + 3 log var_bg)."""
    return 0.5 * (3.0 * math.log(2 * math.pi * math.e) + 3.0 * math.log(config.var_bg))
