"""The PUN policy's steps on hand-made UMaps whose answers are known."""

import math

import numpy as np
import pytest
import torch

from pun_lightning.avs.policy import PolicyConfig, angles_rad, interpolate, keep_mask, scores, select
from pun_lightning.geometry import canonical_anchors, fibonacci_sphere, sample_area_uniform, view_anchors


def _anchors(view):
    return torch.as_tensor(view_anchors(np.asarray(view, float), 2))[None]


def test_interpolation_of_a_constant_map_is_constant_and_weights_follow_softmax_of_radians():
    anchors = _anchors([0, 0, 1.0])
    candidates = torch.as_tensor(sample_area_uniform(200, seed=0))
    np.testing.assert_allclose(interpolate(anchors, torch.full((1, 48), 7.0, dtype=torch.float64), candidates), 7.0)
    # A candidate exactly at anchor 0 (+Z): its neighbours within 30° are anchor 0 and anchors at 27.6°
    # (indices 4 and 5 of the canonical set); weights ∝ exp(−angle in radians).
    umap = torch.zeros(1, 48, dtype=torch.float64)
    umap[0, 0] = 1.0
    value = interpolate(anchors, umap, torch.tensor([[0.0, 0.0, 1.0]], dtype=torch.float64))[0, 0]
    angle = angles_rad(torch.tensor([[0.0, 0.0, 1.0]], dtype=torch.float64), anchors[0])[0]
    near = angle <= math.radians(30)
    expected = 1.0 / torch.exp(-angle[near]).sum()
    assert float(value) == pytest.approx(float(expected))
    assert 1 / 5 <= float(value) <= 1 / 1  # 1 to 5 anchors, near-uniform weights


def _dense_interpolate(anchors, umaps, candidates, radius_deg):
    """The interpolation written densely over every (map, candidate, anchor) triple: the reference."""
    angle = angles_rad(candidates.expand(anchors.shape[0], -1, -1), anchors)  # (T, C, K)
    near = angle <= math.radians(radius_deg)
    near |= torch.zeros_like(near).scatter_(-1, angle.argmin(dim=-1, keepdim=True), True)
    weights = torch.where(near, torch.exp(-angle), torch.zeros_like(angle))
    return (weights * umaps[:, None, :]).sum(-1) / weights.sum(-1)


@pytest.mark.parametrize(("nside", "radius_deg"), [(2, 30.0), (1, 30.0), (2, 5.0), (4, 30.0)])
def test_sparse_interpolation_matches_the_dense_reference_including_candidates_with_no_near_anchor(nside, radius_deg):
    rng = np.random.default_rng(nside)
    past = sample_area_uniform(5, rng)
    anchors = torch.as_tensor(view_anchors(past, nside))
    umaps = torch.as_tensor(rng.uniform(10.0, 30.0, (5, 12 * nside**2)))
    candidates = torch.as_tensor(sample_area_uniform(300, rng))
    expected = _dense_interpolate(anchors, umaps, candidates, radius_deg)
    torch.testing.assert_close(interpolate(anchors, umaps, candidates, radius_deg), expected, rtol=1e-12, atol=1e-12)
    if radius_deg == 5.0:  # most candidates are farther than 5° from every anchor: nearest-anchor values
        nearest = angles_rad(candidates.expand(5, -1, -1), anchors).argmin(-1)
        assert (expected == umaps.gather(1, nearest)).float().mean() > 0.5


def test_select_with_the_callers_anchors_equals_select_computing_them():
    rng = np.random.default_rng(3)
    past = sample_area_uniform(7, rng)
    umaps = torch.as_tensor(rng.uniform(15.0, 35.0, (7, 48)))
    candidates = sample_area_uniform(512, rng)
    assert select(past, umaps, candidates, PolicyConfig(), past_anchors=view_anchors(past, 2)) == select(
        past, umaps, candidates, PolicyConfig()
    )
    with pytest.raises(ValueError, match=r"past_anchors must be \(T, K, 3\)"):
        select(past, umaps, candidates, PolicyConfig(), past_anchors=view_anchors(past, 1))


def test_small_filter_drops_the_least_uncertain_tenth_in_either_metric_direction():
    # One past map over 8 candidates; normalised values 0, .2, .4, .5, .6, .8, .95, 1.
    values = torch.tensor([[10, 12, 14, 15, 16, 18, 19.5, 20]], dtype=torch.float64)
    candidates = torch.as_tensor(fibonacci_sphere(8))
    psnr = keep_mask(values, candidates, candidates[:1], PolicyConfig("psnr", "small", threshold=0.1))
    assert psnr.tolist() == [True] * 6 + [False, False]  # normalised PSNR ≥ 0.9: well predicted, dropped
    mse = keep_mask(values, candidates, candidates[:1], PolicyConfig("mse", "small", threshold=0.1))
    assert mse.tolist() == [False] + [True] * 7  # normalised MSE ≤ 0.1: dropped


def test_top_k_and_single_filters():
    values = torch.arange(40, dtype=torch.float64)[None]
    candidates = torch.as_tensor(fibonacci_sphere(40))
    kept = keep_mask(values, candidates, candidates[:1], PolicyConfig("psnr", "top-k", top_k=32))
    assert kept.sum() == 8 and not kept[-32:].any()  # the 32 highest PSNRs are the least uncertain
    kept = keep_mask(values, candidates, candidates[5:6], PolicyConfig("psnr", "single", single_deg=5.0))
    assert not kept[5] and kept.sum() == 39


def test_aggregations_pick_the_most_uncertain():
    # Two past maps over two candidates: c0 = (1, 100), c1 = (20, 20).
    values = torch.tensor([[1.0, 20.0], [100.0, 20.0]], dtype=torch.float64)
    candidates = torch.as_tensor(fibonacci_sphere(2))

    def pick(metric, aggregation):
        return int(scores(values, candidates, PolicyConfig(metric, aggregation=aggregation)).argmax())

    assert pick("psnr", "all") == 0  # products 100 < 400: c0 is the most uncertain in PSNR
    assert pick("psnr", "add") == 1  # sums 101 > 40: c1
    assert pick("psnr", "last") == 1  # last map 100 > 20: c1
    assert pick("mse", "all") == 1  # for MSE the largest product is the most uncertain
    assert pick("mse", "last") == 0


def test_diff_aggregation_prefers_the_steepest_change():
    far_pair = [[1.0, 0, 0], [math.cos(0.05), math.sin(0.05), 0]]
    near_pair = [[0, 0, 1.0], [0, math.sin(0.02), math.cos(0.02)]]
    candidates = torch.tensor(far_pair + near_pair, dtype=torch.float64)
    values = torch.tensor([[10.0, 11.0, 20.0, 25.0]], dtype=torch.float64)  # slopes 20/rad and 250/rad
    score = scores(values, candidates, PolicyConfig("psnr", aggregation="diff", diff_deg=5.0))
    assert int(score.argmax()) in (2, 3) and float(score.max()) == pytest.approx(5.0 / 0.02, rel=1e-6)


def test_diff_on_a_bank_spacing_uses_the_nearest_candidate_when_none_is_within_the_radius():
    candidates = torch.as_tensor(fibonacci_sphere(512))  # a view bank's spacing: about 9° apart
    angle = angles_rad(candidates, candidates).fill_diagonal_(torch.inf)
    lonely = (angle > math.radians(5.0)).all(dim=1)
    assert lonely.float().mean() > 0.9  # most bank views have no other view within 5°
    values = (20 + 3 * candidates[:, 2] + candidates[:, 0] ** 2)[None]  # a smooth last map
    score = scores(values, candidates, PolicyConfig("psnr", aggregation="diff", diff_deg=5.0))
    assert bool((score > 0).all())  # every candidate has a slope, not 0
    nearest = angle.argmin(dim=1)
    expected = (values[0] - values[0][nearest]).abs() / angle.min(dim=1).values
    torch.testing.assert_close(score[lonely], expected[lonely].double())


def test_coverage_weight_zero_is_pun_and_a_large_weight_picks_the_view_farthest_from_the_past():
    rng = np.random.default_rng(3)
    past = canonical_anchors(2)[[0, 20, 33]]
    umaps = torch.as_tensor(15 + 5 * rng.random((3, 48)))
    candidates = sample_area_uniform(512, seed=2)
    plain = select(past, umaps, candidates, PolicyConfig())
    assert select(past, umaps, candidates, PolicyConfig(coverage_weight=0.0)).index == plain.index
    far = select(past, umaps, candidates, PolicyConfig(filter="disable", coverage_weight=1e6))
    distance = angles_rad(torch.as_tensor(candidates), torch.as_tensor(past)).amin(dim=1)
    assert far.index == int(distance.argmax()) != plain.index
    with pytest.raises(ValueError, match="coverage_weight must be a finite λ ≥ 0"):
        PolicyConfig(coverage_weight=-1.0)


def test_select_end_to_end_and_fallback_when_the_filter_removes_everything():
    rng = np.random.default_rng(0)
    past = canonical_anchors(2)[[0, 20]]
    umaps = torch.as_tensor(15 + 5 * rng.random((2, 48)))
    candidates = sample_area_uniform(512, seed=1)
    info = select(past, umaps, candidates, PolicyConfig())
    assert 0 <= info.index < 512 and not info.fallback and 0 < info.kept < 512
    # τ close to 1 drops everything → the unfiltered set is used and the step says so.
    info = select(past, umaps, candidates, PolicyConfig(threshold=0.999))
    assert info.fallback and info.kept == 512
    # The chosen view is where the interpolated maps are jointly lowest (PSNR): check by brute force.
    values = interpolate(torch.as_tensor(view_anchors(past, 2)), umaps, torch.as_tensor(candidates))
    assert info.index == int(values.prod(dim=0).argmin())


def test_bad_policy_settings_and_umap_shapes():
    with pytest.raises(ValueError, match="unknown filter 'tiny'"):
        PolicyConfig(filter="tiny")
    with pytest.raises(ValueError, match="unknown aggregation"):
        PolicyConfig(aggregation="max")
    with pytest.raises(ValueError, match="50 is not a HEALPix anchor count"):
        select(canonical_anchors(2)[:1], torch.zeros(1, 50), fibonacci_sphere(8), PolicyConfig())
