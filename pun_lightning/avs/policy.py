"""The PUN next-best-view policy (PROTOCOL §4), vectorised in torch over past views, candidates, anchors.

At each step, with past views v_1..v_T and their UMaps U_1..U_T (one value per anchor of each view):

1. interpolate every U_t at every candidate: the anchors of v_t within ``radius_deg`` (30°) of the
   candidate, weighted by softmax(−angle in radians); a candidate with no anchor that close takes its
   nearest anchor's value (possible with nside 1 only);
2. filter redundant candidates (``filter``): ``small`` drops a candidate whose per-map min-max
   normalised *uncertainty* is ≤ τ in any past map (for PSNR/SSIM: normalised value ≥ 1 − τ; for
   MSE/LPIPS: ≤ τ); ``disable`` keeps all; ``top-k`` drops, per past map, the k least uncertain;
   ``single`` drops candidates within ``single_deg`` of a past view;
3. aggregate (``aggregation``) and pick the most uncertain: ``all`` is the product of the raw
   interpolated values over past maps, ``add`` their sum, ``last`` only U_T (argmin for PSNR/SSIM,
   argmax for MSE/LPIPS, from ``pun_lightning.metrics``); ``diff`` picks the largest |ΔU_T| / angle to
   another candidate within ``diff_deg``, or to its nearest other candidate when none is that close
   (512 random candidates are about 9° apart, so most have no neighbour within 5°, and without
   that rule every score was 0 and the first kept candidate was chosen);
4. with ``coverage_weight`` λ > 0 (beyond the paper, which names geometry-aware terms as future work),
   the aggregated score and each candidate's angle to its nearest past view are both min-max
   normalised over the kept candidates and the policy picks the largest score + λ · angle; λ = 0 is
   plain PUN.

When a filter removes every candidate, the step falls back to the unfiltered candidates; the
returned ``StepInfo.fallback`` says so (and selection logs count it).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Literal

import numpy as np
import torch

from pun_lightning.geometry import angular_distance_torch, nside_for_num_anchors, view_anchors
from pun_lightning.metrics import check_metric, uncertainty_sign

FILTERS = ("small", "disable", "top-k", "single")
AGGREGATIONS = ("all", "last", "diff", "add")


@dataclasses.dataclass(frozen=True)
class PolicyConfig:
    """The policy's settings (the ablation axes of the paper).

    Attributes:
        metric: the UMap metric (its direction decides which values are uncertain).
        filter: ``small``, ``disable``, ``top-k`` or ``single``.
        aggregation: ``all``, ``last``, ``diff`` or ``add``.
        threshold: τ of the ``small`` filter.
        top_k: k of the ``top-k`` filter.
        single_deg: radius of the ``single`` filter.
        radius_deg: interpolation neighbourhood.
        diff_deg: neighbourhood of the ``diff`` aggregation.
        coverage_weight: λ of the coverage term (0: the paper's PUN).
    """

    metric: str = "psnr"
    filter: Literal["small", "disable", "top-k", "single"] = "small"
    aggregation: Literal["all", "last", "diff", "add"] = "all"
    threshold: float = 0.1
    top_k: int = 32
    single_deg: float = 5.0
    radius_deg: float = 30.0
    diff_deg: float = 5.0
    coverage_weight: float = 0.0

    def __post_init__(self) -> None:
        check_metric(self.metric)
        if self.filter not in FILTERS:
            raise ValueError(f"policy.filter: unknown filter {self.filter!r}; expected one of {FILTERS}")
        if self.aggregation not in AGGREGATIONS:
            raise ValueError(
                f"policy.aggregation: unknown aggregation {self.aggregation!r}; expected one of {AGGREGATIONS}"
            )
        if not 0.0 <= self.threshold < 1.0:
            raise ValueError(f"policy.threshold must be in [0, 1), got {self.threshold}")
        if not (math.isfinite(self.coverage_weight) and self.coverage_weight >= 0.0):
            raise ValueError(f"policy.coverage_weight must be a finite λ ≥ 0, got {self.coverage_weight}")


@dataclasses.dataclass(frozen=True)
class StepInfo:
    """What one selection step saw: kept candidates, whether the filter fell back, the chosen score."""

    index: int
    kept: int
    fallback: bool
    score: float


def angles_rad(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """(..., N, 3) and (..., M, 3) directions → (..., N, M) angles in radians (the geometry core's)."""
    return angular_distance_torch(a, b)


def interpolate(
    anchors: torch.Tensor, umaps: torch.Tensor, candidates: torch.Tensor, radius_deg: float = 30.0
) -> torch.Tensor:
    """UMaps at candidate directions.

    Only the (candidate, anchor) pairs within ``radius_deg`` enter the softmax, so the arccos and exp are
    taken on those pairs alone (about 7 % of them at 30° with 48 anchors); a candidate with no anchor of
    some map that close takes that map's nearest anchor's value.

    Args:
        anchors: (T, K, 3) anchor directions of each past view.
        umaps: (T, K) values.
        candidates: (C, 3) directions.

    Returns:
        (T, C) interpolated values, in the dtype of ``anchors``.
    """
    num_maps, num_anchors, _ = anchors.shape
    unit_anchors = (anchors / anchors.norm(dim=-1, keepdim=True)).reshape(-1, 3)
    unit_candidates = candidates / candidates.norm(dim=-1, keepdim=True)
    cosine = unit_candidates @ unit_anchors.T  # (C, T·K)
    row, column = torch.nonzero(cosine >= math.cos(math.radians(radius_deg)), as_tuple=True)
    weights = torch.exp(-torch.arccos(cosine[row, column].clamp(max=1.0)))  # softmax(−angle), unnormalised
    cell = row * num_maps + column // num_anchors  # (candidate, map) of each pair, flattened
    values = umaps.reshape(-1).to(weights.dtype)[column]
    total = torch.zeros(candidates.shape[0] * num_maps, dtype=weights.dtype, device=weights.device)
    weighted = torch.zeros_like(total).index_add_(0, cell, weights * values)
    total.index_add_(0, cell, weights)
    result = (weighted / total).view(-1, num_maps)  # (C, T); NaN where no anchor is near
    lonely = total.view(-1, num_maps) == 0
    if lonely.any():
        nearest = cosine.view(-1, num_maps, num_anchors).argmax(dim=-1)  # (C, T)
        fill = umaps.to(result.dtype).gather(1, nearest.T).T
        result = torch.where(lonely, fill, result)
    return result.T


def normalised_uncertainty(values: torch.Tensor, metric: str) -> torch.Tensor:
    """(T, C) interpolated values → each past map's uncertainty min-max normalised over the candidates
    (0: that map's most certain candidate, 1: its least certain), what the ``small`` filter compares with τ."""
    uncertainty = uncertainty_sign(metric) * values  # higher = more uncertain, in every metric
    low = uncertainty.min(dim=1, keepdim=True).values
    return (uncertainty - low) / (uncertainty.max(dim=1, keepdim=True).values - low).clamp_min(1e-12)


def keep_mask(values: torch.Tensor, candidates: torch.Tensor, past: torch.Tensor, config: PolicyConfig) -> torch.Tensor:
    """(T, C) interpolated values → (C,) candidates the redundancy filter keeps."""
    if config.filter == "disable":
        return torch.ones(values.shape[1], dtype=torch.bool, device=values.device)
    if config.filter == "small":
        return ~(normalised_uncertainty(values, config.metric) <= config.threshold).any(dim=0)
    uncertainty = uncertainty_sign(config.metric) * values  # higher = more uncertain, in every metric
    if config.filter == "top-k":
        k = min(config.top_k, values.shape[1])
        dropped = torch.zeros_like(uncertainty, dtype=torch.bool)
        dropped.scatter_(1, uncertainty.topk(k, dim=1, largest=False).indices, True)
        return ~dropped.any(dim=0)
    # single: nothing within single_deg of a past view
    return (angles_rad(candidates, past) > math.radians(config.single_deg)).all(dim=1)


def scores(values: torch.Tensor, candidates: torch.Tensor, config: PolicyConfig) -> torch.Tensor:
    """(T, C) interpolated values → (C,) scores; the policy picks the highest."""
    sign = uncertainty_sign(config.metric)
    if config.aggregation == "all":
        return sign * values.double().prod(dim=0)
    if config.aggregation == "add":
        return sign * values.double().sum(dim=0)
    if config.aggregation == "last":
        return sign * values[-1].double()
    # diff: the steepest change of the last map towards a nearby candidate (the nearest one at least)
    angle = angles_rad(candidates, candidates)
    angle.fill_diagonal_(torch.inf)
    close = angle <= math.radians(config.diff_deg)
    close[torch.arange(len(angle), device=angle.device), angle.argmin(dim=1)] = True
    slope = (values[-1][:, None] - values[-1][None, :]).abs() / angle.clamp_min(1e-9)
    return torch.where(close, slope, torch.zeros_like(slope)).amax(dim=1).double()


def _normalised(values: torch.Tensor, kept: torch.Tensor) -> torch.Tensor:
    """(C,) values min-max normalised over the kept candidates (0 where they are all equal)."""
    low, high = values[kept].min(), values[kept].max()
    return (values.double() - low) / (high - low).clamp_min(1e-12)


def select(
    past_directions: np.ndarray | torch.Tensor,
    past_umaps: torch.Tensor,
    candidates: np.ndarray | torch.Tensor,
    config: PolicyConfig,
    past_anchors: np.ndarray | torch.Tensor | None = None,
) -> StepInfo:
    """The next view among ``candidates``.

    Args:
        past_directions: (T, 3) directions of the views chosen so far (T ≥ 1).
        past_umaps: (T, K) their UMaps (K = 12·nside²; nside follows from K).
        candidates: (C, 3) candidate directions.
        past_anchors: (T, K, 3) the past views' anchor directions, when the caller keeps them (a view's
            anchors do not change between steps); computed here from ``past_directions`` otherwise.

    Returns:
        ``StepInfo`` with the chosen candidate's index.
    """
    umaps = torch.as_tensor(past_umaps)
    if umaps.ndim != 2 or umaps.shape[0] != len(past_directions):
        raise ValueError(
            f"past_umaps must be (T, K) with T = {len(past_directions)} past views, got {tuple(umaps.shape)}"
        )
    nside = nside_for_num_anchors(umaps.shape[1])
    past = torch.as_tensor(np.asarray(past_directions, dtype=np.float64), device=umaps.device)
    if past_anchors is None:
        past_anchors = view_anchors(past.cpu().numpy(), nside)
    anchors = torch.as_tensor(past_anchors, dtype=torch.float64, device=umaps.device)  # (T, K, 3)
    if anchors.shape != (*umaps.shape, 3):
        raise ValueError(f"past_anchors must be (T, K, 3) = {(*umaps.shape, 3)}, got {tuple(anchors.shape)}")
    candidates = torch.as_tensor(np.asarray(candidates, dtype=np.float64), device=umaps.device)
    values = interpolate(anchors, umaps.double(), candidates, config.radius_deg)
    kept = keep_mask(values, candidates, past, config)
    fallback = not bool(kept.any())
    if fallback:
        kept = torch.ones_like(kept)
    aggregated = scores(values, candidates, config)
    if config.coverage_weight > 0:
        aggregated = _normalised(aggregated, kept) + config.coverage_weight * _normalised(
            angles_rad(candidates, past).amin(dim=1), kept
        )
    score = torch.where(kept, aggregated, torch.tensor(-torch.inf, dtype=torch.float64))
    index = int(score.argmax())
    return StepInfo(index=index, kept=int(kept.sum()), fallback=fallback, score=float(score[index]))
