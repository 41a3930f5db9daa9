"""The ``Backbone`` that trains a ``RadianceField`` on the chosen views: the training loop, its
coarse-to-fine schedule, pruning and upsampling."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from pun_lightning.avs.radiance_field.field import ActiveSet, RadianceField, active_voxels, activenerf_loss
from pun_lightning.avs.radiance_field.field_config import RadianceFieldConfig, RadianceFieldError
from pun_lightning.avs.radiance_field.hull import (
    carve_hull,
    hull_block,
    lattice_points,
    reblock,
    voxel_centres,
)
from pun_lightning.avs.radiance_field.sampling import channels_last
from pun_lightning.devices import require_device
from pun_lightning.geometry import camera_rays_torch
from pun_lightning.views import Views


class RadianceFieldBackbone:
    """The ``Backbone`` that trains a ``RadianceField`` on the chosen views (module docstring).

    ``fit(views)`` trains from scratch for ``iterations`` steps (at least ``steps_per_view`` a view);
    ``fit(views, init=field)`` continues ``field`` for ``iterations_per_view`` steps per view added since
    it was trained. ``variance`` trains ActiveNeRF's variance channel with its loss (``retraining``).
    """

    name = "radiance-field"
    needs_eval_views = False
    scores_itself = False

    def __init__(self, config: RadianceFieldConfig | None = None, variance: bool = False, **overrides: Any):
        self.config = dataclasses.replace(config or RadianceFieldConfig(), **overrides)
        self.variance = variance

    def fit(self, views: Views, init: RadianceField | None = None) -> RadianceField:
        config, device = self.config, require_device(self.config.device, "radiance_field.device")
        # Only colour, alpha and poses reach the field: the depth is dropped here, not merely unused.
        views = Views(views.c2w, views.rgba, np.full(views.depth.shape, np.inf, np.float32), views.intrinsics,
                      views.image)  # fmt: skip
        empty = [index for index in range(len(views)) if not (views.rgba[index, ..., 3] > 0).any()]
        if len(empty) == len(views):
            raise RadianceFieldError(f"radiance field on {len(views)} views: every view's mask is empty "
                                     "(alpha 0 everywhere); there is no object to reconstruct")  # fmt: skip
        hull = carve_hull(views, config, device) if config.hull else None
        if init is None:
            steps = max(config.iterations, (config.steps_per_view or 0) * len(views))
            coarse_steps = int(config.coarse_fraction * steps) if config.coarse_resolution < config.resolution else 0
            resolution = config.coarse_resolution if coarse_steps else config.resolution
            offset, size = hull_block(hull, config.half_side, resolution, device)
            grid = channels_last(torch.zeros((1, config.channels, *reversed(size)), device=device))
            variance = torch.zeros((1, 1, *grid.shape[2:]), device=device) if self.variance else None
            field = RadianceField(config, grid, hull, views, 0, variance, offset, resolution)
        else:
            added = max(0, len(views) - len(init.views))
            offset, size = hull_block(hull, config.half_side, init.resolution, device)
            grid = reblock(init.grid.detach(), init.offset, offset, size)
            variance = None
            if self.variance:
                before = init.variance if init.variance is not None else torch.zeros_like(init.grid[:, :1])
                variance = reblock(before.detach(), init.offset, offset, size)
            field = RadianceField(config, grid, hull, views, init.steps, variance, offset, init.resolution)
            steps, coarse_steps = added * config.iterations_per_view, 0
        generator = torch.Generator(device=device).manual_seed(config.seed + 7919 * field.steps)
        pixels = training_pixels(views, device)
        if coarse_steps:
            self._train(field, with_spans(field, pixels), coarse_steps, generator)
            _upsample(field, config.resolution)
            # Prune only a coarse field that has found the object: an empty one would empty the hull.
            if config.hull and config.prune_alpha > 0 and _leaves_empty_space(field, pixels):
                _prune(field, config.prune_alpha, config.prune_dilation)
        self._train(field, with_spans(field, pixels), steps - coarse_steps, generator)
        if steps and not _leaves_empty_space(field, pixels):
            raise RadianceFieldError(
                f"{self._name(field)}: after {field.steps} steps the field is still empty (no "
                "training ray reaches opacity 0.5): see lr, density_shift, iterations"
            )
        return field

    def _train(self, field: RadianceField, pixels: dict[str, torch.Tensor], steps: int,
               generator: torch.Generator) -> None:  # fmt: skip
        if steps <= 0 or len(pixels["rgb"]) == 0:
            return
        active = field._active = ActiveSet(field, active_voxels(field))
        try:
            self._steps(field, active, pixels, steps, generator)
        finally:
            active.write_back()
            field._active = None

    def _steps(self, field: RadianceField, active: ActiveSet, pixels: dict[str, torch.Tensor], steps: int,
               generator: torch.Generator) -> None:  # fmt: skip
        config, count = self.config, len(pixels["rgb"])
        rows = active.rows["grid"]
        # Adam on the active rows only: one kernel a step (9× faster than unfused on a CPU grid).
        optimizer = torch.optim.Adam(list(active.rows.values()), lr=config.lr, fused=True)
        # lr → lr_final over this stage's steps (constant without lr_final)
        decay = 1.0 if config.lr_final is None else (config.lr_final / config.lr) ** (1.0 / max(1, steps - 1))
        for _ in range(steps):
            batch = torch.randint(0, count, (min(config.rays_per_step, count),), generator=generator,
                                  device=field.device)  # fmt: skip
            out = field.render_rays(pixels["origins"][batch], pixels["directions"][batch], generator,
                                    extras=("variance",) if field.variance is not None else (),
                                    spans=(pixels["near"][batch], pixels["far"][batch]))  # fmt: skip
            target, alpha = pixels["rgb"][batch], pixels["alpha"][batch]
            if field.variance is None:
                loss = (out["rgb"] - target).square().mean()
            else:
                loss = activenerf_loss(out["rgb"], target, out["variance"])
            loss = loss + config.opacity_weight * (out["opacity"] - alpha).square().mean()
            if not torch.isfinite(loss):
                raise RadianceFieldError(f"{self._name(field)}: the loss is {float(loss)} at step {field.steps + 1}")
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            # Both terms are means over the whole lattice, taken over the active voxels (the others stay).
            if config.tv_weight:  # the total variation's gradient, in closed form (autograd's took half the fit)
                rows.grad.add_(active.total_variation_grad(rows, field.resolution), alpha=config.tv_weight)
            if config.sh_weight and config.sh_degree:  # d/dc of w·mean(c²) over the higher-order coefficients
                with torch.no_grad():
                    higher = _higher_harmonics(rows)
                    total = higher.shape[1] * higher.shape[2] * field.resolution**3
                    _higher_harmonics(rows.grad).add_(higher, alpha=2.0 * config.sh_weight / total)
            optimizer.step()
            field.steps += 1
            if decay != 1.0:
                for group in optimizer.param_groups:
                    group["lr"] *= decay

    @staticmethod
    def _name(field: RadianceField) -> str:
        return f"radiance field on {len(field.views)} views"


def training_pixels(views: Views, device: torch.device) -> dict[str, torch.Tensor]:
    """Rays of the views' pixels that can meet the object (alpha > 0 within two pixels), with their
    colour on white and alpha; the rest are background that the hull leaves empty."""
    alpha = torch.as_tensor(views.rgba[..., 3], dtype=torch.float32)
    near_object = F.max_pool2d(alpha[:, None], 5, stride=1, padding=2)[:, 0] > 0
    index, rows, cols = near_object.nonzero(as_tuple=True)
    c2w = torch.as_tensor(views.c2w, dtype=torch.float32)[index]
    k = torch.as_tensor(views.intrinsics, dtype=torch.float32)
    origins, directions, _ = camera_rays_torch(c2w, k, *alpha.shape[1:], rows, cols)
    rgb = torch.as_tensor(views.on_white, dtype=torch.float32)[index, rows, cols]
    return {"origins": origins.to(device), "directions": directions.to(device), "rgb": rgb.to(device),
            "alpha": alpha[index, rows, cols].to(device)}  # fmt: skip


@torch.no_grad()
def _leaves_empty_space(field: RadianceField, pixels: dict[str, torch.Tensor], rays: int = 4096) -> bool:
    """Whether some of the first ``rays`` object pixels (alpha ≥ 0.5) render with opacity ≥ 0.5."""
    covered = pixels["alpha"] >= 0.5
    if not covered.any():
        return True  # nothing to cover: an empty field is the right answer
    origins, directions = pixels["origins"][covered][:rays], pixels["directions"][covered][:rays]
    return bool((field.render_rays(origins, directions)["opacity"] >= 0.5).any())


def with_spans(field: RadianceField, pixels: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """The pixels whose rays meet the field's hull, with their spans (a ray that misses it renders
    white and has no density to train)."""
    near, far = field.ray_spans(pixels["origins"], pixels["directions"])
    meets = far > near
    return {key: value[meets] for key, value in pixels.items()} | {"near": near[meets], "far": far[meets]}


@torch.no_grad()
def _prune(field: RadianceField, alpha: float, dilation: int) -> None:
    """Empty-space skipping from the coarse stage's geometry (DVGO's mask cache): hull voxels whose
    density gives less than ``alpha`` per sample step, ``dilation`` voxels away from any that gives
    more, leave the hull."""
    size = field.hull.shape[0]
    raw = field._lookup(field.grid[:, :1], voxel_centres(size, field.config.half_side, field.device))[:, 0]
    occupied = 1.0 - torch.exp(-F.softplus(raw + field.config.density_shift) * field.config.step_ratio) > alpha
    occupied = occupied.view(1, 1, size, size, size).float()
    occupied = F.max_pool3d(occupied, 2 * dilation + 1, stride=1, padding=dilation)[0, 0] > 0
    field.hull = field.hull & occupied
    field._box = None
    offset, size = hull_block(field.hull, field.config.half_side, field.resolution, field.device)  # a smaller block
    field.grid = reblock(field.grid, field.offset, offset, size)
    if field.variance is not None:
        field.variance = reblock(field.variance, field.offset, offset, size)
    field.offset = tuple(offset)


@torch.no_grad()
def _upsample(field: RadianceField, resolution: int) -> None:
    """The field on the resolution³ lattice: its block there, each voxel the coarse field's trilinear
    value at its position (``F.interpolate(..., align_corners=True)`` of the whole lattice, on the block)."""
    offset, size = hull_block(field.hull, field.config.half_side, resolution, field.device)
    points = lattice_points(offset, size, field.config.half_side, resolution, field.device)
    shape = tuple(reversed(size))

    def finer(grid: torch.Tensor) -> torch.Tensor:
        values = field._lookup(grid.detach(), points)  # (D·H·W, C) in [z, y, x] order
        return channels_last(values.T.reshape(1, grid.shape[1], *shape))

    field.grid = finer(field.grid)
    if field.variance is not None:
        field.variance = finer(field.variance)
    field.offset, field.resolution = tuple(offset), resolution


def _higher_harmonics(rows: torch.Tensor) -> torch.Tensor:
    """The view of (K, 1 + 3·n) rows' colour coefficients above degree 0 (n > 1 per channel)."""
    per_channel = (rows.shape[1] - 1) // 3
    return rows[:, 1:].unflatten(1, (3, per_channel))[:, :, 1:]
