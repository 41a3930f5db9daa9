"""The radiance-field backbone and the baselines that retrain it (pun_lightning.avs.radiance_field,
pun_lightning.avs.retraining), on the real view banks of tests/avs/conftest.py at small size."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch

from pun_lightning.avs.backbones import make_backbone
from pun_lightning.avs.radiance_field import (
    RadianceField,
    RadianceFieldBackbone,
    RadianceFieldConfig,
    carve_hull,
    exclusive_segment_cumsum,
)
from pun_lightning.avs.scoring import Scorer
from pun_lightning.geometry import fibonacci_sphere
from pun_lightning.views import Views

#: A small field for tests: a few seconds a fit on 2 cores.
SMALL = RadianceFieldConfig(resolution=32, coarse_resolution=16, iterations=80, iterations_per_view=10,
                            rays_per_step=1024, hull_resolution=32)  # fmt: skip
#: Smaller still, where only the mechanics are tested.
TINY = dataclasses.replace(SMALL, resolution=16, coarse_resolution=8, iterations=30, iterations_per_view=5,
                           rays_per_step=512, hull_resolution=16)  # fmt: skip


def _env(tiny_banks):
    from pun_lightning.avs.environment import BankEnvironment
    from pun_lightning.formats.banks import find_banks

    return BankEnvironment(find_banks(tiny_banks)[0])


def test_packed_compositing_equals_the_dense_product_of_transmittances():
    """The segment sums behind ``render_rays`` against the textbook loop, ray by ray."""
    torch.manual_seed(0)
    depth = torch.rand(12) * 2
    ray = torch.tensor([0, 0, 0, 2, 2, 3, 3, 3, 3, 5, 5, 5])
    before = exclusive_segment_cumsum(depth, ray, 6)
    weights = torch.exp(-before) * (1 - torch.exp(-depth))
    for r in range(6):
        alphas = 1 - torch.exp(-depth[ray == r])
        transmittance = torch.cumprod(torch.cat([torch.ones(1), 1 - alphas[:-1]]), dim=0)
        torch.testing.assert_close(weights[ray == r], transmittance * alphas)


def test_config_refuses_bad_values_and_unknown_keys():
    with pytest.raises(ValueError, match=r"radiance_field: invalid sh_degree=3"):
        RadianceFieldConfig(sh_degree=3)
    with pytest.raises(ValueError, match=r"radiance_field: invalid hull_votes=0, hull_fraction=1.5"):
        RadianceFieldConfig(hull_votes=0, hull_fraction=1.5)
    with pytest.raises(ValueError, match=r"radiance_field: unknown key\(s\) \['iteration'\]"):
        make_backbone("radiance-field", {"iteration": 10})
    with pytest.raises(ValueError, match="backbone: 'nerf' is not one of"):
        make_backbone("nerf")
    assert make_backbone("radiance-field", {}, object_scale=1.0).config.half_side == pytest.approx(0.525)


@pytest.mark.blender
def test_the_field_never_reads_depth_and_learns_it_from_colour(tiny_banks):
    env = _env(tiny_banks)
    views = env.observe(fibonacci_sphere(6))
    backbone = RadianceFieldBackbone(SMALL)
    field = backbone.fit(views)
    no_depth = Views(views.c2w, views.rgba, np.full(views.depth.shape, np.nan, np.float32), views.intrinsics,
                     views.image)  # fmt: skip
    again = backbone.fit(no_depth)
    torch.testing.assert_close(field.grid, again.grid, rtol=0, atol=0)  # seeded, and depth plays no part
    assert np.isinf(field.views.depth).all()  # what the field keeps of the views has no depth at all

    maps = field.render_maps(views.c2w[:2], views.intrinsics, 64, 64)
    assert maps["rgb"].shape == (2, 64, 64, 3) and maps["opacity"].shape == (2, 64, 64)
    assert 0 <= maps["opacity"].min() and maps["opacity"].max() <= 1 + 1e-5
    covered = maps["opacity"] >= 0.5
    assert covered.any() and np.isfinite(maps["depth"][covered]).all() and np.isinf(maps["depth"][~covered]).all()
    true_depth = views.depth[:2]
    both = covered & np.isfinite(true_depth)
    assert np.median(np.abs(maps["depth"][both] - true_depth[both])) < 0.1  # the geometry is learnt from colour
    assert np.abs(field.points()).max() <= SMALL.half_side + 1e-4


@pytest.mark.slow  # two fits and the scoring of 40 views
@pytest.mark.blender
def test_more_views_reconstruct_better(tiny_banks):
    env = _env(tiny_banks)
    eval_views = env.eval_views()
    scorer = Scorer(eval_views, *env.mesh(), backbone=RadianceFieldBackbone(SMALL), coverage_px=64)
    few, many = scorer.score(env.observe(fibonacci_sphere(2)), [2])[2], scorer.score(eval_views, [40])[40]
    assert many["psnr"] > few["psnr"] + 2 and many["cr"] > few["cr"]


@pytest.mark.blender
def test_a_warm_start_continues_the_previous_field_per_added_view(tiny_banks):
    env = _env(tiny_banks)
    views = env.observe(fibonacci_sphere(5))
    backbone = RadianceFieldBackbone(TINY)
    first = backbone.fit(views[:3])
    assert first.steps == TINY.iterations and first.resolution == TINY.resolution
    grid_before = first.grid.clone()
    second = backbone.fit(views, init=first)
    assert second.steps == TINY.iterations + 2 * TINY.iterations_per_view
    torch.testing.assert_close(first.grid, grid_before)  # the previous field is left as it was
    assert not torch.equal(second.grid, first.grid)
    # the hull is recarved from all five views: it only shrinks
    assert not (second.hull & ~carve_hull(views[:3], TINY, torch.device("cpu"))).any()


@pytest.mark.blender
@pytest.mark.parametrize("method", ["wd", "activenerf", "nvf"])
def test_the_retraining_baselines_choose_views_and_time_their_retraining(tiny_banks, method):
    from pun_lightning.avs.methods import make_selector
    from pun_lightning.avs.retraining import NVFConfig, nvf_entropy_floor
    from pun_lightning.avs.rollout import rollout

    env = _env(tiny_banks)
    # ActiveNeRF's loss (divided by the variance) learns slowly: 5 steps a view do not keep a 1-view
    # field's density through the second view's hull, 10 do.
    config = dataclasses.replace(TINY, iterations_per_view=10)
    logs = [rollout(env, make_selector(method, radiance_field=config), 3, 0, 16)[0] for _ in range(2)]
    log = logs[0]
    assert log.timings["retrain_s"] > 0 and log.timings["select_s"] > 0
    assert [step["field_steps"] for step in log.steps[1:]] == [30, 40]
    # WD's entropy and ActiveNeRF's variance are positive; NVF's bound lies above its floor (a negative one)
    floor = nvf_entropy_floor(NVFConfig()) if method == "nvf" else 0.0
    assert all(np.isfinite(step["score"]) and step["score"] > floor for step in log.steps[1:])
    np.testing.assert_array_equal(logs[0].c2w, logs[1].c2w)  # seeded: the same views again


def test_nvf_entropy_on_a_two_sample_ray_worked_by_hand():
    from pun_lightning.avs.retraining import NVFConfig, nvf_ray_entropy

    config = NVFConfig(d0=0.0)  # no distance scaling: the bound itself
    alpha, visibility = torch.tensor([0.5, 0.5]), torch.tensor([1.0, 0.0])
    variance, t, ray = torch.tensor([0.01, 0.04]), torch.tensor([2.0, 2.5]), torch.zeros(2, dtype=torch.long)
    # α' = [V + β(1 − V)] α + (1 − β)(1 − V)(1 − e^−0.01): the seen sample keeps 0.5, the unseen one
    unseen = 0.95 * 0.5 + 0.05 * (1 - math.exp(-0.01))
    w = [0.5, 0.5 * unseen]
    # the mixture: the seen sample (w₁·V₁), the background (1 − Σw), the unknown (w₂·(1 − V₂))
    components = [(w[0], 0.01), (1 - sum(w), 1e-4), (w[1], 1.0)]
    log_2pie = 1.5 * math.log(2 * math.pi * math.e)
    bound = sum(c * (-math.log(c + 1e-9) + 3 * math.log(var + 1e-9) + log_2pie) for c, var in components)
    floor = log_2pie + 1.5 * math.log(1e-4)
    assert bound > floor
    got = nvf_ray_entropy(alpha, visibility, variance, t, ray, 1, config)
    assert got.item() == pytest.approx(bound, rel=1e-5)
    # seen everywhere, the unknown component is empty; a ray with no sample sits at the floor
    seen = nvf_ray_entropy(alpha, torch.ones(2), torch.tensor([0.1, 0.2]), t, ray, 1, config).item()
    components = [(0.5, 0.1), (0.25, 0.2), (0.25, 1e-4)]
    assert seen == pytest.approx(
        sum(c * (-math.log(c + 1e-9) + 3 * math.log(var + 1e-9) + log_2pie) for c, var in components), rel=1e-5
    )
    # a bound below the floor is clipped to it
    assert nvf_ray_entropy(alpha, torch.ones(2), variance, t, ray, 1, config).item() == pytest.approx(floor)
    empty = torch.zeros(0)
    assert nvf_ray_entropy(empty, empty, empty, empty, empty.long(), 1, config).item() == pytest.approx(floor)
    # close to the camera the entropy is scaled down towards the floor: (d / d0)², d = 0.5 · 2 + ... / Σw
    near = nvf_ray_entropy(alpha, visibility, variance, t / 4, ray, 1, NVFConfig(d0=1.0)).item()
    depth = (w[0] * 0.5 + w[1] * 0.625) / sum(w)
    assert near == pytest.approx((bound - floor) * depth**2 + floor, rel=1e-5)


def test_nvf_visibility_is_one_in_front_of_a_wall_and_zero_behind_it_and_out_of_sight():
    from pun_lightning.avs.retraining import visibility_grid
    from pun_lightning.geometry import intrinsics, look_at_directions

    config = dataclasses.replace(SMALL, resolution=16)
    grid = torch.full((1, 4, 16, 16, 16), -30.0)
    grid[:, 0, 7:9] = 30.0  # an opaque wall at z ≈ 0 across the box (grid indexed [z, y, x])
    c2w = look_at_directions(np.array([[0.0, 0.0, 1.0]]), 2.732)
    views = Views(
        c2w, np.zeros((1, 32, 32, 4), np.float32), np.full((1, 32, 32), np.inf, np.float32), intrinsics(30.0, 32)
    )
    field = RadianceField(config, grid.contiguous(memory_format=torch.channels_last_3d), None, views)
    v = visibility_grid(field, 8)  # cells of side 2·half/8; the camera on +Z sees the middle cells
    assert v[6, 3:5, 3:5].min() > 0.99  # in front of the wall, on the axis
    assert v[1, 3:5, 3:5].max() < 0.01  # behind it
    # the two cells the wall cuts (centres at z = ±0.13) are seen: each is seen where its part nearest
    # the camera is; the next cell behind (z = −0.39, half a diagonal from the wall's back) is not
    assert v[3:5, 3:5, 3:5].min() > 0.99 and v[2, 3:5, 3:5].max() < 0.01
    assert v[6, 0, 0] == 0.0  # a corner cell the 30° camera does not have in its image


def test_activenerf_needs_a_variance_channel():
    field = RadianceField(SMALL, torch.zeros((1, 4, 8, 8, 8)), None, None)
    with pytest.raises(ValueError, match="no variance channel"):
        field.render_rays(torch.tensor([[0.0, 0.0, 3.0]]), torch.tensor([[0.0, 0.0, -1.0]]), extras=("variance",))


def test_wd_entropy_and_the_activenerf_loss_on_a_three_sample_ray_worked_by_hand():
    from pun_lightning.avs.radiance_field import activenerf_loss, ray_entropy

    # optical depths 0.5, 1, 2: α = 1 − e^−τ, T = e^−(τ before), w = T α
    tau = torch.tensor([0.5, 1.0, 2.0])
    ray = torch.zeros(3, dtype=torch.long)
    weights = torch.exp(-exclusive_segment_cumsum(tau, ray, 1)) * (1 - torch.exp(-tau))
    by_hand = [1 - math.exp(-0.5), math.exp(-0.5) * (1 - math.exp(-1)), math.exp(-1.5) * (1 - math.exp(-2))]
    torch.testing.assert_close(weights, torch.tensor(by_hand))
    background = math.exp(-3.5)  # the light that passes all three: 1 − Σ w
    entropy = -sum(w * math.log(w) for w in by_hand) - background * math.log(background)
    assert ray_entropy(weights, ray, 1).item() == pytest.approx(entropy, rel=1e-5)
    # a ray with no sample: all weight on the background, entropy 0
    assert ray_entropy(torch.zeros(0), torch.zeros(0, dtype=torch.long), 1).item() == pytest.approx(0.0, abs=1e-5)

    beta2 = torch.tensor([0.5, 0.2, 0.1])
    variance = (weights.square() * beta2).sum()  # β̄² = Σ w² β²
    rgb, target = torch.tensor([[0.2, 0.4, 0.6]]), torch.tensor([[0.3, 0.4, 0.4]])
    squared = 0.1**2 + 0.0 + 0.2**2
    expected = squared / (2 * variance.item()) + 0.5 * math.log(variance.item())
    assert activenerf_loss(rgb, target, variance[None]).item() == pytest.approx(expected, rel=1e-5)


@pytest.mark.blender
def test_empty_masks_and_a_nan_loss_are_clear_errors(tiny_banks):
    from pun_lightning.avs.radiance_field import RadianceFieldError

    views = _env(tiny_banks).observe(fibonacci_sphere(2))
    empty = Views(views.c2w, np.zeros_like(views.rgba), views.depth, views.intrinsics)
    with pytest.raises(RadianceFieldError, match="radiance field on 2 views: every view's mask is empty"):
        RadianceFieldBackbone(TINY).fit(empty)
    with pytest.raises(RadianceFieldError, match=r"the loss is (nan|inf) at step 2"):
        RadianceFieldBackbone(dataclasses.replace(TINY, lr=float("inf"))).fit(views)


@pytest.mark.blender
def test_too_few_steps_to_leave_empty_space_is_an_error_not_an_empty_reconstruction(tiny_banks):
    from pun_lightning.avs.radiance_field import RadianceFieldError

    views = _env(tiny_banks).observe(fibonacci_sphere(3))
    with pytest.raises(RadianceFieldError, match="after 10 steps the field is still empty"):
        RadianceFieldBackbone(dataclasses.replace(TINY, iterations=10)).fit(views)  # density starts at softplus(−8)


def _textured_sphere(c2w: np.ndarray, size: int = 32, radius: float = 0.5, supersample: int = 3) -> Views:
    """Exact renders of a sphere with a smooth 3D colour texture, worked out per ray (no Blender): straight
    colour and alpha averaged over ``supersample``² rays a pixel, z-depth at the pixel centre."""
    from pun_lightning.geometry import camera_rays, intrinsics

    k = intrinsics(30.0, size)
    fine = intrinsics(30.0, size * supersample)
    rgba, depth = [], []
    for pose in c2w:
        origins, directions = camera_rays(pose, fine, size * supersample, size * supersample)
        b = (origins * directions).sum(-1)
        disc = b**2 - ((origins**2).sum(-1) - radius**2)
        hit = disc > 0
        t = np.where(hit, -b - np.sqrt(np.maximum(disc, 0)), np.inf)
        points = origins + directions * np.where(hit, t, 0)[:, None]
        colour = 0.5 + 0.35 * np.sin(4 * points + np.array([0.0, 1.0, 2.0]))
        tiles = lambda a: a.reshape(size, supersample, size, supersample, -1).mean((1, 3))  # noqa: E731
        alpha = tiles(hit[:, None].astype(np.float64))
        summed = tiles(colour * hit[:, None])
        rgba.append(np.concatenate([np.where(alpha > 0, summed / np.maximum(alpha, 1e-9), 0), alpha], -1))
        centre = camera_rays(pose, k, size, size)
        b0 = (centre[0] * centre[1]).sum(-1)
        d0 = b0**2 - ((centre[0] ** 2).sum(-1) - radius**2)
        t0 = np.where(d0 > 0, -b0 - np.sqrt(np.maximum(d0, 0)), np.inf)
        depth.append((t0 * -(centre[1] @ pose[:3, 2])).reshape(size, size))  # along the camera's −Z
    return Views(np.asarray(c2w), np.asarray(rgba, np.float32), np.asarray(depth, np.float32), k)


@pytest.mark.slow  # five small fits: about 10 s on an idle 2-core machine
def test_on_a_textured_sphere_psnr_rises_with_views_and_a_warm_start_continues():
    """The backbone on an object whose every pixel is known exactly: more views reconstruct it better
    at held-out poses, and a warm start continues the previous field rather than training anew."""
    from pun_lightning.avs.radiance_field import RadianceFieldError
    from pun_lightning.geometry import look_at_directions
    from pun_lightning.metrics import ImageMetrics

    config = dataclasses.replace(SMALL, iterations=60, iterations_per_view=10, rays_per_step=512)
    views = _textured_sphere(look_at_directions(fibonacci_sphere(12), 2.732))
    held_out = _textured_sphere(look_at_directions(-fibonacci_sphere(7)[1:], 2.732))  # other directions
    truth = torch.from_numpy(held_out.on_white)

    def score(field) -> float:
        images = field.render(held_out.c2w, held_out.intrinsics, 32, 32)
        return float(ImageMetrics()(torch.from_numpy(images), truth)["psnr"].mean())

    backbone = RadianceFieldBackbone(config)
    first = backbone.fit(views[np.arange(6)])
    two, six, twelve = score(backbone.fit(views[np.arange(2)])), score(first), score(backbone.fit(views))
    assert twelve > six > two and twelve > two + 3, (two, six, twelve)  # measured: 19.9, 25.8, 26.8 dB

    warm = backbone.fit(views[np.arange(7)], init=first)
    assert warm.steps == first.steps + config.iterations_per_view
    try:  # the same 10 steps from scratch: nowhere near (or not even out of empty space)
        restart = score(RadianceFieldBackbone(dataclasses.replace(config, iterations=10)).fit(views[np.arange(7)]))
    except RadianceFieldError:
        restart = -np.inf
    assert score(warm) > six - 0.5 and score(warm) > restart + 3, (six, score(warm), restart)


def _dense_total_variation(grid: torch.Tensor, active: torch.Tensor, resolution: int) -> torch.Tensor:
    """The total variation over the pairs of active neighbours of a (1, C, D, H, W) grid, written out:
    each axis the sum of squared differences over the lattice's count of differences."""
    count = grid.shape[1] * (resolution - 1) * resolution**2
    values, mask = grid[0], active.view(grid.shape[2:])
    total = torch.zeros((), dtype=grid.dtype)
    for dim in (0, 1, 2):
        both = mask.narrow(dim, 1, mask.shape[dim] - 1) & mask.narrow(dim, 0, mask.shape[dim] - 1)
        total = total + (values.diff(dim=dim + 1).square() * both).sum() / count
    return total


def test_the_closed_form_total_variation_gradient_is_autograds():
    from pun_lightning.avs.radiance_field import ActiveSet, channels_table

    generator = torch.Generator().manual_seed(0)
    grid = torch.randn((1, 4, 7, 5, 6), generator=generator, dtype=torch.float64)
    grid = grid.contiguous(memory_format=torch.channels_last_3d)
    resolution = 9  # the block is part of a 9³ lattice
    field = RadianceField(TINY, grid, None, None, offset=(1, 2, 0), resolution=resolution)
    for active in (torch.rand(7 * 5 * 6, generator=generator) < 0.6, torch.ones(7 * 5 * 6, dtype=torch.bool)):
        voxels = ActiveSet(field, active)
        dense = grid.detach().clone().requires_grad_(True)
        _dense_total_variation(dense, active, resolution).backward()
        expected = channels_table(dense.grad.contiguous(memory_format=torch.channels_last_3d))[voxels.index]
        got = voxels.total_variation_grad(voxels.rows["grid"].detach(), resolution)
        torch.testing.assert_close(got, expected, rtol=1e-12, atol=1e-14)


def test_take_rows_is_advanced_indexing_bit_for_bit():
    """The field's gathers (corner rows, neighbours, hull cells, per-sample rays) moved from advanced
    indexing to ``take_rows`` without changing a bit of a fit (FIELD_REVISION unchanged)."""
    from pun_lightning.avs.radiance_field import take_rows

    generator = torch.Generator().manual_seed(0)
    table = torch.randn((50, 13), generator=generator)
    index = torch.randint(0, 50, (30, 8), generator=generator)
    assert torch.equal(take_rows(table, index), table[index])
    assert take_rows(table, index).shape == (30, 8, 13)
    flags = torch.rand(50, generator=generator) > 0.5
    assert torch.equal(take_rows(flags, index[:, 0]), flags[index[:, 0]])
    remap = torch.randperm(50, generator=generator)
    assert torch.equal(take_rows(remap, index), remap[index])
    assert take_rows(table, index[:0]).shape == (0, 8, 13)


def test_trilinear_is_grid_sample_in_value_and_gradient():
    import torch.nn.functional as F

    from pun_lightning.avs.radiance_field import trilinear

    generator = torch.Generator().manual_seed(0)
    grid = torch.randn((1, 5, 7, 5, 6), generator=generator, dtype=torch.float64)
    grid = grid.contiguous(memory_format=torch.channels_last_3d).requires_grad_(True)
    size = torch.tensor([6, 5, 7], dtype=torch.float64)  # x, y, z
    points = torch.rand((500, 3), generator=generator, dtype=torch.float64) * (size + 1) - 1  # some outside
    expected = F.grid_sample(grid, (2 * points / (size - 1) - 1).view(1, -1, 1, 1, 3), align_corners=True,
                             padding_mode="border").view(5, -1).T  # fmt: skip
    got = trilinear(grid, points)
    torch.testing.assert_close(got, expected)
    weights = torch.randn(expected.shape, generator=generator, dtype=torch.float64)
    (want,) = torch.autograd.grad((expected * weights).sum(), grid)
    (have,) = torch.autograd.grad((got * weights).sum(), grid)
    torch.testing.assert_close(have, want)
    with torch.no_grad():
        torch.testing.assert_close(trilinear(grid, points), expected)


def test_a_field_on_the_hulls_block_renders_as_the_whole_lattice():
    """A field keeps only the block of the lattice around its hull (``hull_block``): it renders as the
    whole lattice does, the voxels beyond the block being ones that no sample reads."""
    from pun_lightning.avs.radiance_field import hull_block, reblock

    generator = torch.Generator().manual_seed(0)
    size = TINY.resolution
    lattice = (torch.randn((1, 4, size, size, size), generator=generator) * 4).contiguous(
        memory_format=torch.channels_last_3d
    )
    hull = torch.zeros((size, size, size), dtype=torch.bool)
    hull[4:10, 5:12, 3:9] = True  # [z, y, x]
    offset, shape = hull_block(hull, TINY.half_side, size, torch.device("cpu"))
    assert shape != [size] * 3  # a block, not the lattice
    block = RadianceField(TINY, reblock(lattice, (0, 0, 0), offset, shape), hull, None, offset=offset, resolution=size)
    whole = RadianceField(TINY, lattice, hull, None)
    directions = torch.nn.functional.normalize(torch.randn((512, 3), generator=generator), dim=-1)
    origins = -2.7 * directions + 0.3 * torch.randn((512, 3), generator=generator)
    for key in ("rgb", "opacity"):
        torch.testing.assert_close(
            block.render_rays(origins, directions)[key], whole.render_rays(origins, directions)[key]
        )


def test_ray_spans_march_each_ray_its_own_length_and_find_what_marching_every_step_finds():
    """``ray_spans`` marches each ray only through its span of the box, in chunks of rays of like length:
    the spans are those of marching every ray all the box's steps, to the bit (rays that miss the box,
    graze it, or cross it)."""
    import math

    generator = torch.Generator().manual_seed(1)
    size = TINY.resolution
    hull = torch.zeros((size, size, size), dtype=torch.bool)
    hull[3:11, 6:9, 2:13] = True  # [z, y, x]
    hull[9:12, 2:5, 4:6] = True
    field = RadianceField(TINY, torch.zeros((1, 4, size, size, size)), hull, None)
    directions = torch.nn.functional.normalize(torch.randn((3000, 3), generator=generator), dim=-1)
    origins = -2.7 * directions + 0.8 * torch.randn((3000, 3), generator=generator)
    enter, leave = field.ray_spans(origins, directions)

    near, far = field._box_span(origins, directions)  # the march of every step, as written before
    voxel = 2 * TINY.half_side / size
    low, high = field._box
    count = max(1, math.ceil(float((high - low).norm()) / voxel))
    t = near[:, None] + torch.arange(count, dtype=torch.float32)[None] * voxel
    hit = (t <= far[:, None] + voxel) & field.in_hull(origins[:, None] + t[..., None] * directions[:, None])
    rows = torch.arange(len(t))
    first, last = hit.float().argmax(dim=1), count - 1 - hit.flip(1).float().argmax(dim=1)
    any_hit = hit.any(dim=1)
    assert 0.2 < any_hit.float().mean() < 0.8  # some rays meet the hull, some miss it
    assert torch.equal(enter, torch.where(any_hit, (t[rows, first] - voxel).clamp_min(0.0), 0.0))
    assert torch.equal(leave, torch.where(any_hit, t[rows, last] + voxel, 0.0))


def test_samples_are_packed_as_the_mask_of_every_step_packs_them():
    """``_samples`` builds each ray's samples from its own count (``prefix_lengths``), not from a mask
    over the longest span's steps: the same rays, distances and points to the bit, spans of zero, of
    whole steps and of every length included, with jitter and without."""
    import math

    from pun_lightning.avs.radiance_field import prefix_lengths

    generator = torch.Generator().manual_seed(2)
    field = RadianceField(TINY, torch.zeros((1, 4, 8, 8, 8)), None, None)
    step = TINY.step_ratio * 2 * TINY.half_side / field.resolution
    directions = torch.nn.functional.normalize(torch.randn((4000, 3), generator=generator), dim=-1)
    origins = -2.7 * directions
    near = 1.0 + torch.rand(4000, generator=generator)
    far = near + torch.rand(4000, generator=generator) * 40 * step
    far[:500] = near[:500]  # empty spans
    far[500:1000] = near[500:1000] + torch.randint(1, 30, (500,), generator=generator) * step  # whole steps
    for jitter_from in (torch.Generator().manual_seed(3), None):
        state = None if jitter_from is None else jitter_from.get_state()
        ray, t, points, _ = field.samples(origins, directions, jitter_from, (near, far))
        if state is not None:  # the mask of every step, with the same jitter, as written before
            jitter = torch.rand((4000, 1), generator=torch.Generator().set_state(state))
        else:
            jitter = torch.full((4000, 1), 0.5)
        count = max(1, math.ceil(float((far - near).max()) / step))
        every = near[:, None] + (torch.arange(count, dtype=torch.float32)[None] + jitter) * step
        inside = every < far[:, None]
        want_ray = inside.nonzero(as_tuple=True)[0]
        want_t = every[inside]
        assert torch.equal(ray, want_ray) and torch.equal(t, want_t)
        assert torch.equal(points, origins[want_ray] + want_t[:, None] * directions[want_ray])
        assert torch.equal(prefix_lengths(near, far, jitter[:, 0], step, count), inside.sum(dim=1))


@pytest.mark.blender
def test_training_updates_every_voxel_that_a_sample_reaches(tiny_banks):
    """Adam steps only the active voxels (``active_voxels``): every trilinear corner of every sample
    inside the hull must be one of them."""
    from pun_lightning.avs.radiance_field import active_voxels, corners, training_pixels

    env = _env(tiny_banks)
    views = env.observe(fibonacci_sphere(8))
    field = RadianceFieldBackbone(TINY).fit(views)
    pixels = training_pixels(views, torch.device("cpu"))
    _, _, points, _ = field.samples(pixels["origins"], pixels["directions"], torch.Generator().manual_seed(1))
    index, _ = corners(field._voxel_units(points), field.grid.shape[2:])
    active = active_voxels(field)
    assert active[index].all() and not active.all()


@pytest.mark.gpu
@pytest.mark.blender  # its banks are rendered
def test_the_same_fit_runs_on_cuda_one_switch_away(tiny_banks):
    """``device: cuda`` is the whole change: the same code fits one object there, about as well."""
    assert torch.cuda.is_available(), "this test is marked gpu: run it with -m gpu on a machine with a CUDA device"
    env = _env(tiny_banks)
    views, eval_views = env.observe(fibonacci_sphere(12)), env.eval_views()
    scores = {}
    for device in ("cpu", "cuda"):
        field = RadianceFieldBackbone(dataclasses.replace(SMALL, device=device)).fit(views)
        assert field.grid.device.type == device
        images = field.render(eval_views.c2w, eval_views.intrinsics, *eval_views.rgba.shape[1:3])
        scores[device] = float(-10 * np.log10(np.mean((images - eval_views.on_white) ** 2)))
    assert abs(scores["cuda"] - scores["cpu"]) < 1.0, scores


@pytest.mark.gpu
@pytest.mark.blender  # its banks are rendered
def test_a_retraining_baseline_runs_on_cuda(tiny_banks):
    """WD on ``device: cuda``: its fields are fitted there, and it chooses distinct views, seeded."""
    from pun_lightning.avs.methods import make_selector
    from pun_lightning.avs.rollout import rollout

    env = _env(tiny_banks)
    config = dataclasses.replace(TINY, iterations_per_view=10, device="cuda")
    logs = [rollout(env, make_selector("wd", radiance_field=config), 4, 0, 16)[0] for _ in range(2)]
    assert [step["field_steps"] for step in logs[0].steps[1:]] == [30, 40, 50]
    assert all(np.isfinite(step["score"]) and step["score"] > 0 for step in logs[0].steps[1:])
    assert len({tuple(np.round(c2w[:3, 3], 6)) for c2w in logs[0].c2w}) == 4
    np.testing.assert_array_equal(logs[0].c2w, logs[1].c2w)


@pytest.mark.blender
def test_the_learning_rate_decays_to_lr_final_and_fits_the_training_views_closer(tiny_banks):
    """``lr_final``: Adam's rate decays over each stage; at the same steps the training views are
    fitted closer than at a constant rate (which leaves the grid jittering by about ``lr`` a step)."""
    env = _env(tiny_banks)
    views = env.observe(fibonacci_sphere(8))
    height, width = views.rgba.shape[1:3]

    def training_psnr(field) -> float:
        images = field.render(views.c2w, views.intrinsics, height, width)
        return float(np.mean(-10 * np.log10(((images - views.on_white) ** 2).reshape(len(views), -1).mean(1))))

    config = dataclasses.replace(SMALL, iterations=300)  # enough steps for the constant rate to stall
    constant = RadianceFieldBackbone(config).fit(views)
    same = RadianceFieldBackbone(config, lr_final=config.lr).fit(views)  # a decay to lr itself is no decay
    torch.testing.assert_close(same.grid, constant.grid, rtol=0, atol=0)
    decayed = RadianceFieldBackbone(config, lr_final=config.lr / 10).fit(views)
    # +0.18 dB here (views of 4 samples cap it; +1.5 dB on a 32-sample validation bank at 96³)
    assert training_psnr(decayed) > training_psnr(constant) + 0.1


def test_a_cell_records_a_setting_added_later_only_when_it_is_set():
    from pun_lightning.app.evaluate import EvaluateConfig

    before = EvaluateConfig(methods=["random"], banks="unused").cell_settings("random")["radiance_field"]
    assert "lr_final" not in before  # cells scored before the key existed stay comparable
    after = EvaluateConfig(methods=["random"], banks="unused", radiance_field={"lr_final": 0.03})
    assert after.cell_settings("random")["radiance_field"]["lr_final"] == 0.03
    with pytest.raises(ValueError, match=r"radiance_field: invalid lr_final=0.5"):
        RadianceFieldConfig(lr_final=0.5)


def test_greedy_field_adds_the_candidate_whose_field_is_best_at_the_evaluation_views(tiny_banks):
    from pun_lightning.avs.greedy_field import GreedyFieldSelector, mean_psnr
    from pun_lightning.avs.rollout import candidate_set, rollout

    env = _env(tiny_banks)
    config = dataclasses.replace(TINY, object_scale=env.object_scale)
    log, views = rollout(env, GreedyFieldSelector("greedy-field", config, candidates=2), 2, seed=0,
                         num_candidates=16)  # fmt: skip
    assert len({tuple(np.round(d, 6)) for d in views.directions}) == 2  # no view twice
    step = log.steps[1]
    tried = candidate_set(env, 0, 1, 16)[:2]  # step 1's first two candidates (neither is the first view)
    truth = env.eval_views()
    scores = []
    for direction in tried:  # each fitted again, from scratch, with the first view
        field = RadianceFieldBackbone(config).fit(
            Views.concatenate([views[np.array([0])], env.observe(direction[None])])
        )
        scores.append(mean_psnr(field.render(truth.c2w, truth.intrinsics, *truth.rgba.shape[1:3]), truth.on_white))
    np.testing.assert_allclose(step["requested"], tried[int(np.argmax(scores))])  # the best of them was added
    assert step["field_psnr"] == pytest.approx(max(scores), abs=1e-6)  # the same fit, to the bit
    assert step["tried"] == 2 and log.timings["retrain_s"] > 0


def test_steps_per_view_grows_a_fit_with_its_views_and_leaves_old_records_comparable(tiny_banks):
    from pun_lightning.avs.radiance_field import recorded

    env = _env(tiny_banks)
    views = env.bank.views[np.arange(0, 96, 24)]  # 4 views
    config = dataclasses.replace(TINY, object_scale=env.object_scale, coarse_resolution=TINY.resolution)
    assert RadianceFieldBackbone(config).fit(views).steps == TINY.iterations
    grown = dataclasses.replace(config, steps_per_view=20)  # 4 views × 20 > 30 iterations
    assert RadianceFieldBackbone(grown).fit(views).steps == 80
    assert RadianceFieldBackbone(grown).fit(views[np.arange(1)]).steps == TINY.iterations  # at least iterations
    assert "steps_per_view" not in recorded(dataclasses.asdict(config))  # at None, as cells scored before it
    assert recorded(dataclasses.asdict(grown))["steps_per_view"] == 20
    with pytest.raises(ValueError, match="steps_per_view"):
        RadianceFieldConfig(steps_per_view=0)
