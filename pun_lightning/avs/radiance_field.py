"""A radiance field trained from scratch on the chosen views: explicit voxel grids in pure PyTorch.

The reconstruction backbone that can tell view sets apart (the fused points reproject the chosen
views with their true depth and saturate, docs/avs.md). It is a DVGO / Plenoxels-style field with no
compiled extension, so the same code runs on the CPU and on CUDA:

- **Field.** One grid of ``1 + 3·(sh_degree + 1)²`` channels over the scene box: density (softplus of
  the first channel, shifted so the empty field starts nearly transparent) and colour (a sigmoid of
  degree-0, or degree-0 and 1, spherical-harmonic coefficients), stored channels-last. Trilinear
  lookups by ``trilinear`` (``grid_sample``'s values, gathered from the channels-last table).
- **Rays.** Every pixel of the chosen views (RGB and alpha; their depth is never read), composited on
  white as the data is: ``C = Σ wᵢ cᵢ + (1 − Σ wᵢ)``, ``wᵢ = Tᵢ αᵢ``, ``αᵢ = 1 − exp(−σᵢ δᵢ)``.
- **Empty space.** A visual hull carved from the chosen views' alpha masks (a voxel is outside when a
  view that sees it sees background there) and cut to the scene's ball: samples outside it are
  skipped and have no density, in training and in rendering. The hull is recarved when views are
  added. The grid is kept only on the block of the lattice around the hull (``_block``).
- **Training.** Adam on a batch of rays a step, photometric MSE plus an opacity term against the
  views' alpha and a total-variation term on the grid, both on the voxels that the hull's samples
  reach (``_ActiveSet``); coarse-to-fine (``coarse_resolution`` for the
  first ``coarse_fraction`` of the steps, then the grid is upsampled to ``resolution``).
- **Warm start.** ``fit(views, init=previous)`` continues ``previous`` (its grid and step count) for
  ``iterations_per_view`` steps per added view: the paper's incremental protocol, used by the
  retraining baselines (``pun_lightning.avs.nerf_selectors``).
- **Outputs.** ``render`` gives RGB on white (the ``Reconstruction`` protocol); ``render_maps`` also
  opacity, expected depth along −Z and, on request, each ray's weight entropy (WD) and rendered
  variance (ActiveNeRF); ``render_rays`` also the packed samples themselves, and ``transmittance``
  the light that reaches a point from a camera (NVF's visibility); ``points()`` un-projects the
  expected depth of the chosen views' covered pixels, for Acc / Comp / CR.

The scene box is the cube of half-side ``box_margin · object_scale / 2`` around the origin: objects
are centred with bounding-box diagonal ``object_scale`` (``pun_lightning.geometry.DEFAULT_OBJECT_SCALE``),
so every object fits it whatever its proportions.
"""

from __future__ import annotations

import bisect
import dataclasses
import math
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from pun_lightning.geometry import DEFAULT_OBJECT_SCALE, camera_rays_torch, project_torch
from pun_lightning.views import Views

#: The revision of the fit's numerics: raised whenever the same settings give other numbers (evaluate's
#: ``resume`` keeps no cell of another revision). 2: the hull cut to the scene's ball, training on the
#: hull's active voxels only, lookups by ``trilinear`` (2026-12-18); 1: before.
FIELD_REVISION = 2

_SH_C0, _SH_C1 = 0.28209479177387814, 0.4886025119029199
_SH_C2 = (1.0925484305920792, -1.0925484305920792, 0.31539156525252005, -1.0925484305920792, 0.5462742152960396)


@dataclasses.dataclass(frozen=True)
class RadianceFieldConfig:
    """Settings of the radiance-field backbone (the ``radiance_field`` key of evaluate / select configs).

    Args:
        resolution: voxels per side of the final grid.
        coarse_resolution: voxels per side for the first ``coarse_fraction`` of the steps of a fit
            from scratch (equal to ``resolution``: no coarse stage).
        coarse_fraction: share of the steps at the coarse resolution.
        iterations: Adam steps of a fit from scratch.
        iterations_per_view: steps per added view of a warm-started fit (``fit(views, init=...)``).
        rays_per_step: rays per Adam step, drawn from the pixels the views' hull reaches.
        step_ratio: distance between samples along a ray, in voxels of the current grid.
        lr: Adam's learning rate for the grid.
        density_shift: added to the density channel before the softplus, so the untrained field is
            transparent (α ≈ 3·10⁻⁴ per sample): hull voxels no training ray reaches stay empty
            instead of rendering as grey haze.
        opacity_weight: weight of the squared error between rendered opacity and the views' alpha.
        tv_weight: weight of the total variation of the grid (mean squared neighbour difference).
        sh_degree: 0 (view-independent colour), 1 or 2 (4 or 9 spherical-harmonic coefficients per
            channel: view-dependent colour, for highlights).
        sh_step: the coefficients above degree 0 enter the colour multiplied by this. Adam moves every
            value by about ``lr`` a step whatever its gradient, so this is their learning rate relative
            to ``lr`` (at 1 they swing the colour of a voxel from view to view and overfit the views).
        sh_weight: weight of the mean square of the coefficients above degree 0 (a penalty that keeps
            colour view-independent where the views do not ask otherwise; 0: none).
        hull: carve empty space from the views' masks (False: the whole box is sampled).
        hull_resolution: voxels per side of the hull grid.
        hull_alpha: a view sees background where its alpha, dilated by one pixel, is below this.
        hull_votes: a voxel is carved when at least this many of the views that see it see background
            there (1: any view, the classic visual hull; more: a consensus, so that a thin part that a
            few views miss through partial pixel coverage is not carved).
        hull_fraction: and when at least this share of the views that see it do (0: no share asked),
            so the consensus grows with the number of views.
        prune_alpha: after the coarse stage, hull voxels whose density stops less than this fraction
            of the light per sample step leave the hull (0: no pruning); warm starts do not prune.
        prune_dilation: voxels kept around every voxel above ``prune_alpha``.
        box_margin: the scene box's half-side as a multiple of half the object's diagonal.
        object_scale: the object's bounding-box diagonal in world units (``objects.scale``); None: the
            object's own, which ``evaluate``, ``select`` and the rollout callback fill in from the
            environment (a bank's ``object_scale``, a mesh file's scale;
            ``pun_lightning.avs.backbones.backbone_settings``), and the default framing
            (``DEFAULT_OBJECT_SCALE``) for a field built outside one.
        render_batch: rays per forward pass when rendering (bounds memory).
        device: torch device of the field (``cpu``, ``cuda``).
        seed: seeds ray batches and sample jitter (a fit is deterministic on one machine).
    """

    resolution: int = 64
    coarse_resolution: int = 32
    coarse_fraction: float = 0.4
    iterations: int = 300
    iterations_per_view: int = 40
    rays_per_step: int = 2048
    step_ratio: float = 1.0
    lr: float = 0.3
    density_shift: float = -8.0
    opacity_weight: float = 1.0
    tv_weight: float = 0.2
    sh_degree: int = 0
    sh_step: float = 1.0
    sh_weight: float = 0.0
    hull: bool = True
    hull_resolution: int = 64
    hull_alpha: float = 0.5
    hull_votes: int = 1
    hull_fraction: float = 0.0
    prune_alpha: float = 1e-3
    prune_dilation: int = 2
    box_margin: float = 1.05
    object_scale: float | None = None
    render_batch: int = 32_768
    device: str = "cpu"
    seed: int = 0

    def __post_init__(self) -> None:
        checks = {
            "resolution": self.resolution >= 4,
            "coarse_resolution": 4 <= self.coarse_resolution <= self.resolution,
            "coarse_fraction": 0.0 <= self.coarse_fraction < 1.0,
            "iterations": self.iterations >= 1,
            "iterations_per_view": self.iterations_per_view >= 0,
            "rays_per_step": self.rays_per_step >= 1,
            "step_ratio": self.step_ratio > 0,
            "lr": self.lr > 0,
            "opacity_weight": self.opacity_weight >= 0,
            "tv_weight": self.tv_weight >= 0,
            "sh_degree": self.sh_degree in (0, 1, 2),
            "sh_weight": self.sh_weight >= 0,
            "sh_step": self.sh_step > 0,
            "hull_resolution": self.hull_resolution >= 4,
            "hull_alpha": 0.0 < self.hull_alpha <= 1.0,
            "hull_votes": self.hull_votes >= 1,
            "hull_fraction": 0.0 <= self.hull_fraction <= 1.0,
            "prune_alpha": 0.0 <= self.prune_alpha < 1.0,
            "prune_dilation": self.prune_dilation >= 0,
            "box_margin": self.box_margin >= 1.0,
            "object_scale": self.object_scale is None or self.object_scale > 0,
            "render_batch": self.render_batch >= 1,
        }
        bad = [name for name, ok in checks.items() if not ok]
        if bad:
            raise ValueError("radiance_field: invalid " + ", ".join(f"{name}={getattr(self, name)!r}" for name in bad))

    @property
    def half_side(self) -> float:
        scale = DEFAULT_OBJECT_SCALE if self.object_scale is None else self.object_scale
        return self.box_margin * scale / 2.0

    @property
    def channels(self) -> int:
        return 1 + 3 * (self.sh_degree + 1) ** 2


class RadianceField:
    """A trained field: the grid, the hull it was trained in, and the views it was trained on.

    Made by ``RadianceFieldBackbone.fit``; ``render`` / ``points`` are the ``Reconstruction`` protocol.
    """

    def __init__(self, config: RadianceFieldConfig, grid: torch.Tensor, hull: torch.Tensor | None, views: Views,
                 steps: int = 0, variance: torch.Tensor | None = None, offset: tuple[int, int, int] = (0, 0, 0),
                 resolution: int | None = None):  # fmt: skip
        self.config = config
        # The grid is a block of the resolution³ lattice over the scene box (voxel i of an axis at
        # −half + i·2·half/(resolution − 1)): (1, C, D, H, W), indexed [z, y, x], stored channels-last,
        # its first voxel at lattice index ``offset`` (x, y, z). The block is the hull's bounding box
        # and a margin (``_block``): no sample lies outside it, so the voxels beyond it are never read.
        self.grid = grid
        self.offset = tuple(int(value) for value in offset)
        self.resolution = grid.shape[-1] if resolution is None else resolution
        self.hull = hull  # (R_h, R_h, R_h) bool, or None: the whole box
        self.views = views
        self.steps = steps  # Adam steps so far, from scratch and warm starts together
        self.variance = variance  # (1, 1, D, H, W) raw ActiveNeRF variance channel on the same block, or None
        self._points: np.ndarray | None = None
        self._box: tuple[torch.Tensor, torch.Tensor] | None = None
        self._active: _ActiveSet | None = None  # while training: the voxels that Adam updates (``_ActiveSet``)

    @property
    def device(self) -> torch.device:
        return self.grid.device

    # -- sampling -------------------------------------------------------------------------------------

    def _bounds(self) -> tuple[torch.Tensor, torch.Tensor]:
        """The (3,) corners of the box that rays are sampled in: the hull's bounding box, or the scene box."""
        return hull_bounds(self.hull, self.config.half_side, self.device)

    @torch.no_grad()
    def ray_spans(self, origins: torch.Tensor, directions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(R,) distances where each ray enters and leaves the hull (the scene box without a hull),
        padded by one hull voxel; ``near == far`` for a ray that misses it. Found by marching one hull
        voxel at a time: the hull is dilated by a voxel, so every part of it is at least three voxels
        thick and none is stepped over."""
        near, far = self._box_span(origins, directions)
        if self.hull is None:
            return near, far
        voxel = 2 * self.config.half_side / self.hull.shape[0]
        step = voxel
        low, high = self._box
        count = max(1, math.ceil(float((high - low).norm()) / step))
        enter = torch.zeros_like(near)
        leave = torch.zeros_like(near)
        offsets = torch.arange(count, device=self.device, dtype=origins.dtype) * step
        # Each ray is marched only as far as its span through the box (the steps beyond are not valid):
        # two more steps than the span holds, for rounding, so every valid step is marched and a ray
        # gets what marching all ``count`` steps gives. Rays are taken in order of that length.
        needed = (torch.searchsorted(offsets, (far + step - near).contiguous(), right=True) + 2).clamp_max(count)
        needed, order = torch.sort(needed, stable=True)
        lengths = needed.tolist()
        start = 0
        while start < len(order):
            stop = _chunk_end(lengths, start, 2_000_000)
            length = lengths[stop - 1]
            part = order[start:stop]
            t = take_rows(near, part)[:, None] + offsets[None, :length]
            valid = t <= take_rows(far, part)[:, None] + step
            points = take_rows(origins, part)[:, None] + t[..., None] * take_rows(directions, part)[:, None]
            hit = valid & self.in_hull(points)
            any_hit = hit.any(dim=1)
            first = hit.float().argmax(dim=1)
            last = length - 1 - hit.flip(1).float().argmax(dim=1)
            rows = torch.arange(len(t), device=self.device)
            enter[part] = torch.where(any_hit, (t[rows, first] - voxel).clamp_min(0.0), 0.0)
            leave[part] = torch.where(any_hit, t[rows, last] + voxel, 0.0)
            start = stop
        return enter, leave

    def _box_span(self, origins: torch.Tensor, directions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        if self._box is None:
            self._box = self._bounds()
        low, high = self._box
        inverse = 1.0 / torch.where(directions.abs() < 1e-9, torch.full_like(directions, 1e-9), directions)
        t0, t1 = (low - origins) * inverse, (high - origins) * inverse
        near = torch.minimum(t0, t1).amax(dim=-1).clamp_min(0.0)
        far = torch.maximum(t0, t1).amin(dim=-1)
        return near, torch.maximum(far, near)

    @torch.no_grad()
    def _samples(self, origins: torch.Tensor, directions: torch.Tensor, generator: torch.Generator | None,
                 spans: tuple[torch.Tensor, torch.Tensor] | None = None):  # fmt: skip
        """The samples of a batch of rays inside their spans (``ray_spans``) and the hull, packed ray by ray.

        Returns ``ray`` (M,) each sample's ray (ascending), ``t`` (M,) its distance, ``points`` (M, 3)
        and the spacing ``step`` (world units). Sample positions carry no gradient (the grid does)."""
        near, far = spans if spans is not None else self.ray_spans(origins, directions)
        step = self.config.step_ratio * 2 * self.config.half_side / self.resolution
        count = max(1, math.ceil(float((far - near).max()) / step)) if len(near) else 1
        if generator is not None:
            jitter = torch.rand(len(origins), generator=generator, device=self.device)
        else:
            jitter = torch.full((len(origins),), 0.5, device=self.device)
        # A ray's samples are t_k = near + (k + jitter)·step for k < count while t_k < far: a prefix of
        # the k (t_k grows with k), so the packed samples are each ray's first n of them, in ray order.
        n = _prefix_lengths(near, far, jitter, step, count)
        ray = torch.repeat_interleave(torch.arange(len(near), device=self.device), n)
        k = torch.arange(len(ray), device=self.device) - take_rows(torch.cumsum(n, 0) - n, ray)
        t = take_rows(near, ray) + (k.to(origins.dtype) + take_rows(jitter, ray)) * step
        points = take_rows(origins, ray) + t[:, None] * take_rows(directions, ray)
        if self.hull is not None:
            keep = self.in_hull(points)
            ray, t, points = ray[keep], t[keep], points[keep]
        return ray, t, points, step

    def in_hull(self, points: torch.Tensor) -> torch.Tensor:
        half, size = self.config.half_side, self.hull.shape[0]
        index = ((points + half) / (2 * half) * size).floor().long()
        within = ((index >= 0) & (index < size)).all(dim=-1)
        index = index.clamp(0, size - 1)
        flat = (index[..., 2] * size + index[..., 1]) * size + index[..., 0]
        return within & take_rows(self.hull.reshape(-1), flat)

    def _lookup(self, grid: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
        """(M, C) trilinear values of the block ``grid`` (the field's grid or its variance) at (M, 3) world
        points (``trilinear``)."""
        return trilinear(grid, self._voxel_units(points))

    def _voxel_units(self, points: torch.Tensor) -> torch.Tensor:
        half = self.config.half_side
        offset = torch.tensor(self.offset, dtype=points.dtype, device=points.device)
        return (points + half) * ((self.resolution - 1) / (2 * half)) - offset

    def _values(self, points: torch.Tensor, name: str) -> torch.Tensor:
        """(M, C) values of the grid (``name`` "grid") or the variance at world points: from the block, or
        while training from the active rows that carry the gradient."""
        if self._active is None:
            return self._lookup(getattr(self, name), points)
        return self._active.lookup(name, self._voxel_units(points))

    # -- rendering ------------------------------------------------------------------------------------

    def render_rays(self, origins: torch.Tensor, directions: torch.Tensor, generator: torch.Generator | None = None,
                    extras: tuple[str, ...] = (),
                    spans: tuple[torch.Tensor, torch.Tensor] | None = None) -> dict[str, torch.Tensor]:  # fmt: skip
        """Composite rays on white. Returns ``rgb`` (R, 3), ``opacity`` (R,), ``t`` (R,) expected distance,
        and, when named in ``extras``: ``entropy`` (R,) of the weights with the background's (WD), and
        ``variance`` (R,) rendered variance Σ wᵢ² βᵢ² (ActiveNeRF), with the packed per-sample ``ray``,
        ``weights`` and ``beta2`` (M,), and ``variance_reduction`` (R,), ActiveNeRF's acquisition
        Σᵢ [βᵢ² − (1/βᵢ² + wᵢ²/β̄²)⁻¹]; ``samples``: the packed per-sample ``ray``, ``t``, ``points``,
        ``alpha`` (1 − e^−σδ) and ``colour``, for acquisitions that recomposite the ray (NVF).

        Samples are packed (only those inside the hull exist) and composited with segment sums: the
        transmittance before a sample is exp(−Σ of the optical depths before it on its ray), from one
        float64 cumulative sum over the batch minus each ray's start."""
        rays = len(origins)
        ray, t, points, step = self._samples(origins, directions, generator, spans)
        values = self._values(points, "grid")  # (M, C)
        depth = self._optical_depth(values[:, 0], step)
        before = exclusive_segment_cumsum(depth, ray, rays)
        weights = torch.exp(-before) * (1.0 - torch.exp(-depth))
        colour = self._colour(values[:, 1:], take_rows(directions, ray))
        zeros = torch.zeros(rays, device=self.device)
        opacity = zeros.index_add(0, ray, weights)
        rgb = torch.zeros((rays, 3), device=self.device).index_add(0, ray, weights[:, None] * colour)
        out = {"rgb": rgb + (1.0 - opacity)[:, None], "opacity": opacity,
               "t": zeros.index_add(0, ray, weights * t) / opacity.clamp_min(1e-6)}  # fmt: skip
        if "entropy" in extras:
            out["entropy"] = ray_entropy(weights, ray, rays)
        if "samples" in extras:
            out.update(ray=ray, t=t, points=points, alpha=1.0 - torch.exp(-depth), colour=colour)
        if "variance" in extras or "variance_reduction" in extras:
            if self.variance is None:
                raise ValueError("this field has no variance channel (train it with ActiveNeRF's loss)")
            beta2 = beta_squared(self._values(points, "variance")[:, 0])
            variance = zeros.index_add(0, ray, weights.square() * beta2)
            out.update(ray=ray, weights=weights, beta2=beta2, variance=variance)
            if "variance_reduction" in extras:  # ActiveNeRF's acquisition: the variance one more view removes
                after = 1.0 / (1.0 / beta2 + weights.square() / variance.clamp_min(1e-10)[ray])
                out["variance_reduction"] = zeros.index_add(0, ray, beta2 - after)
        return out

    @torch.no_grad()
    def transmittance(self, origins: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
        """(R,) the transmittance exp(−∫σ) from each of (R, 3) ``origins`` to its (R, 3) ``target``, with
        the samples of ``render_rays`` (midpoints, no jitter) up to the target."""
        offset = targets - origins
        distance = offset.norm(dim=-1)
        directions = offset / distance.clamp_min(1e-9)[:, None]
        near, far = self.ray_spans(origins, directions)
        far = torch.minimum(far, distance)
        ray, _, points, step = self._samples(origins, directions, None, (near, torch.maximum(far, near)))
        depth = self._optical_depth(self._values(points, "grid")[:, 0], step)
        return torch.exp(-torch.zeros(len(origins), device=self.device).index_add(0, ray, depth))

    def _optical_depth(self, raw_density: torch.Tensor, step: float) -> torch.Tensor:
        """(M,) σδ of samples ``step`` apart from the grid's raw density channel (σ per voxel of distance)."""
        voxel = 2 * self.config.half_side / self.resolution
        return F.softplus(raw_density + self.config.density_shift) * (step / voxel)

    def _colour(self, coefficients: torch.Tensor, directions: torch.Tensor) -> torch.Tensor:
        if self.config.sh_degree == 0:
            return torch.sigmoid(coefficients)
        c = coefficients.view(len(coefficients), 3, -1)
        x, y, z = directions.unbind(-1)
        basis = [torch.full_like(x, _SH_C0), -_SH_C1 * y, _SH_C1 * z, -_SH_C1 * x]
        if self.config.sh_degree == 2:  # the real harmonics of degree 2, in 3D Gaussian splatting's order
            basis += [
                _SH_C2[0] * x * y,
                _SH_C2[1] * y * z,
                _SH_C2[2] * (2 * z * z - x * x - y * y),
                _SH_C2[3] * x * z,
                _SH_C2[4] * (x * x - y * y),
            ]
        basis = torch.stack(basis, dim=-1)[:, None]
        if self.config.sh_step != 1.0:
            basis = torch.cat([basis[..., :1], basis[..., 1:] * self.config.sh_step], dim=-1)
        return torch.sigmoid((c * basis).sum(dim=-1) / _SH_C0)

    @torch.no_grad()
    def render_maps(self, c2w: np.ndarray, intrinsics: np.ndarray, height: int, width: int,
                    extras: tuple[str, ...] = ()) -> dict[str, np.ndarray]:  # fmt: skip
        """``rgb`` (N, H, W, 3) on white, ``opacity`` (N, H, W), ``depth`` (N, H, W) expected depth along
        −Z (``inf`` where opacity < 0.5), and any ``extras`` of ``render_rays`` as (N, H, W) maps."""
        poses = torch.as_tensor(np.asarray(c2w, np.float64).reshape(-1, 4, 4), dtype=torch.float32, device=self.device)
        k = torch.as_tensor(intrinsics, dtype=torch.float32, device=self.device)
        origins, directions, cosine = camera_rays_torch(poses, k, height, width)
        parts: dict[str, list[torch.Tensor]] = {}
        for start in range(0, len(origins), self.config.render_batch):
            chunk = slice(start, start + self.config.render_batch)
            out = self.render_rays(origins[chunk], directions[chunk], extras=extras)
            out["depth"] = torch.where(out["opacity"] >= 0.5, out["t"] * cosine[chunk], torch.inf)
            for key in ("rgb", "opacity", "depth", *(e for e in extras if e in out)):
                parts.setdefault(key, []).append(out[key])
        shape = (len(poses), height, width)
        return {key: torch.cat(value).reshape(*shape, -1).squeeze(-1).cpu().numpy() for key, value in parts.items()}

    def render(self, c2w: np.ndarray, intrinsics: np.ndarray, height: int, width: int) -> np.ndarray:
        """(N, H, W, 3) float32 images on white (the ``Reconstruction`` protocol)."""
        return self.render_maps(c2w, intrinsics, height, width)["rgb"].astype(np.float32)

    def points(self) -> np.ndarray:
        """(P, 3) points at the expected depth of the chosen views' pixels that the field covers and
        their masks show (for Acc / Comp / CR; the views' true depth is not used)."""
        if self._points is None:
            height, width = self.views.rgba.shape[1:3]
            maps = self.render_maps(self.views.c2w, self.views.intrinsics, height, width)
            chunks = []
            for index in range(len(self.views)):
                keep = np.isfinite(maps["depth"][index]) & self.views.mask[index]
                rows, cols = np.nonzero(keep)
                c2w = torch.as_tensor(self.views.c2w[index : index + 1], dtype=torch.float32).expand(len(rows), 4, 4)
                k = torch.as_tensor(self.views.intrinsics, dtype=torch.float32)
                origins, directions, cosine = camera_rays_torch(c2w, k, height, width, torch.as_tensor(rows),
                                                                torch.as_tensor(cols))  # fmt: skip
                distance = torch.as_tensor(maps["depth"][index][rows, cols]) / cosine
                chunks.append((origins + distance[:, None] * directions).numpy())
            self._points = np.concatenate(chunks).astype(np.float64) if chunks else np.zeros((0, 3))
        return self._points


#: Samples per gather when no gradient is kept (rendering): bounds the (M, 8, C) corner values.
_LOOKUP_CHUNK = 1 << 18


def trilinear(grid: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
    """(M, C) trilinear values of a (1, C, D, H, W) grid at (M, 3) points in voxel units, (x, y, z)
    indexing (W, H, D), clamped to the grid's border: ``F.grid_sample(grid, 2·points/(size − 1) − 1,
    align_corners=True, padding_mode="border")``, equal to it up to rounding
    (tests/avs/test_radiance_field.py), with no gradient to the points.

    It gathers the 8 corners from the grid's channels-last table, one row of C values per voxel (a view
    of a grid stored ``torch.channels_last_3d``; any other layout is copied), and its backward adds the
    weighted gradients back with one ``index_add_``. On the CPU, grid_sample's 3D kernel runs on one
    thread per batch item and touches C planes per corner. ``benchmarks/radiance_field_profile.py``
    times both on a fit's lookups (2026-12-18, 2 threads): ``grid_sample`` took 1.1–1.3× as long at 4
    channels and 2.3× at 13 (view-dependent colour)."""
    channels, size = grid.shape[1], grid.shape[2:]
    table = grid.permute(0, 2, 3, 4, 1).reshape(-1, channels)
    if torch.is_grad_enabled() and grid.requires_grad:
        return _Trilinear.apply(table, *_corners(points, size))
    parts = [_gather(table, *_corners(points[start : start + _LOOKUP_CHUNK], size))
             for start in range(0, len(points), _LOOKUP_CHUNK)]  # fmt: skip
    return torch.cat(parts) if parts else table.new_zeros((0, channels))


def _corners(points: torch.Tensor, size: torch.Size) -> tuple[torch.Tensor, torch.Tensor]:
    """(M, 8) flat table rows of the voxels around each point (in voxel units) and their (M, 8) trilinear
    weights, the x index fastest; coordinates outside the grid are clamped to its border."""
    depth, height, width = size
    extent = torch.tensor([width - 1, height - 1, depth - 1], dtype=points.dtype, device=points.device)
    position = torch.minimum(points.clamp_min(0.0), extent)
    low = torch.minimum(position.floor(), (extent - 1.0).clamp_min(0.0))
    fraction = position - low
    ix, iy, iz = low.long().unbind(-1)
    base = (iz * height + iy) * width + ix
    plane = height * width
    offsets = torch.tensor([0, 1, width, width + 1, plane, plane + 1, plane + width, plane + width + 1],
                           device=points.device)  # fmt: skip
    fx, fy, fz = fraction.unbind(-1)
    wx, wy, wz = (torch.stack([1.0 - f, f], dim=-1) for f in (fx, fy, fz))
    weights = (wz[:, :, None, None] * wy[:, None, :, None] * wx[:, None, None, :]).reshape(-1, 8)
    return base[:, None] + offsets, weights


def take_rows(table: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
    """``table[index]``: the rows (dim 0) of ``table`` at an integer ``index`` of any shape, by one
    ``index_select``. The same values as advanced indexing, which on the CPU copies them element by
    element: a fit's lookups with their backward pass take 1.2× as long with it, and a 20-view fit
    1.3× (``benchmarks/radiance_field_profile.py``, ``benchmarks/radiance_field_ab.py``; docs/avs.md)."""
    return table.index_select(0, index.reshape(-1)).view(*index.shape, *table.shape[1:])


def _gather(table: torch.Tensor, index: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
    return torch.bmm(weights[:, None, :], take_rows(table, index)).squeeze(1)


class _Trilinear(torch.autograd.Function):
    """``_gather`` with the table's gradient by one ``index_add_`` (autograd's would go through
    ``index_put_`` with accumulation, 1.2× slower)."""

    @staticmethod
    def forward(ctx, table: torch.Tensor, index: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
        ctx.save_for_backward(index, weights)
        ctx.rows = table.shape[0]
        return _gather(table, index, weights)

    @staticmethod
    def backward(ctx, grad: torch.Tensor) -> tuple[torch.Tensor, None, None]:
        index, weights = ctx.saved_tensors
        channels = grad.shape[1]
        spread = (weights[..., None] * grad[:, None, :]).reshape(-1, channels)
        table_grad = grad.new_zeros((ctx.rows, channels)).index_add_(0, index.reshape(-1), spread)
        return table_grad, None, None


class _ActiveSet:
    """The voxels of a field's block that training updates: those within reach of the hull (every
    trilinear corner of every sample, ``_active_voxels``). Adam steps their rows only, (K, C) leaves
    ``rows[name]``, and the total variation is taken over their neighbour pairs; the voxels beyond
    never receive a photometric gradient and keep their values. ``write_back`` puts the rows into
    the block."""

    def __init__(self, field: RadianceField, voxels: torch.Tensor):
        self.field = field
        self.index = voxels.nonzero()[:, 0]  # (K,) flat rows of the block's table, [z, y, x] order
        count = len(self.index)
        self.remap = torch.full((voxels.numel(),), count, dtype=torch.long, device=voxels.device)
        self.remap[self.index] = torch.arange(count, device=voxels.device)  # inactive voxels: the zero row K
        self.size = field.grid.shape[2:]
        self.rows = {name: _table(grid)[self.index].clone().requires_grad_(True)
                     for name in ("grid", "variance") if (grid := getattr(field, name)) is not None}  # fmt: skip
        # (K, 6) each active voxel's neighbours along ±x, ±y, ±z, as active rows; itself where the
        # neighbour is outside the block or inactive (a difference of zero).
        depth, height, width = self.size
        own = torch.arange(count, device=voxels.device)
        neighbours = []
        axes = ((1, width, self.index % width), (width, height, self.index // width % height),
                (width * height, depth, self.index // (width * height)))  # fmt: skip
        for stride, length, coordinate in axes:
            for step, inside in ((-stride, coordinate > 0), (stride, coordinate < length - 1)):
                row = self.remap[(self.index + step).clamp(0, voxels.numel() - 1)]
                neighbours.append(torch.where(inside & (row < count), row, own))
        self.neighbours = torch.stack(neighbours, dim=1) if count else own.new_zeros((0, 6))

    def lookup(self, name: str, points: torch.Tensor) -> torch.Tensor:
        rows = self.rows[name]
        padded = torch.cat([rows, rows.new_zeros((1, rows.shape[1]))])
        index, weights = _corners(points, self.size)
        return _Trilinear.apply(padded, take_rows(self.remap, index), weights)

    @torch.no_grad()
    def total_variation_grad(self, rows: torch.Tensor, resolution: int) -> torch.Tensor:
        """The gradient of the total variation (the squared differences of neighbouring voxels, each
        axis a mean over the whole resolution³ lattice's n differences) over the pairs of active
        voxels, in closed form: 2/n · Σ over a voxel's neighbours of (its value − theirs). One gather."""
        scale = 2.0 / (rows.shape[1] * (resolution - 1) * resolution**2)
        return (rows * 6.0 - take_rows(rows, self.neighbours).sum(dim=1)).mul_(scale)

    @torch.no_grad()
    def write_back(self) -> None:
        for name, rows in self.rows.items():
            grid = getattr(self.field, name)
            _table(grid)[self.index] = rows.detach()


def _table(grid: torch.Tensor) -> torch.Tensor:
    """(D·H·W, C) rows of a channels-last (1, C, D, H, W) grid, a view of it."""
    table = grid.permute(0, 2, 3, 4, 1).reshape(-1, grid.shape[1])
    if table.data_ptr() != grid.data_ptr() or not table.is_contiguous():
        raise ValueError("the field's grid must be stored channels-last (torch.channels_last_3d)")
    return table


def _prefix_lengths(
    near: torch.Tensor, far: torch.Tensor, jitter: torch.Tensor, step: float, count: int
) -> torch.Tensor:
    """(R,) for each ray the number n of k in [0, count) with near + (k + jitter)·step < far, as the
    float32 arithmetic of ``_samples`` has it: the real-number count, within one of it, set exactly by
    the samples on either side of the boundary (the k below the window are checked to be in front)."""
    estimate = torch.ceil((far.double() - near.double()) / step - jitter.double()).long().clamp(0, count)
    window = estimate[:, None] + torch.arange(-2, 2, device=near.device)  # k = estimate − 2 … estimate + 1
    t = near[:, None] + (window.to(near.dtype) + jitter[:, None]) * step
    inside = (t < far[:, None]) & (window >= 0) & (window < count)
    # the window holds the boundary: the k below it are all in front (t grows with k), the last is not
    if bool(((window[:, 0] >= 0) & ~inside[:, 0]).any()) or bool(inside[:, -1].any()):
        raise RuntimeError("radiance field: a ray's sample count is off its estimate by more than one")
    return (window[:, 0].clamp_min(0) + inside.sum(dim=1)).clamp_max(count)


def _chunk_end(lengths: list[int], start: int, budget: int) -> int:
    """The end of the longest run of rays from ``start`` whose (ascending) ``lengths`` march at most ``budget``
    points together, each as long as the run's last (at least one ray)."""
    ends = range(start + 1, len(lengths) + 1)
    return start + max(1, bisect.bisect_right(ends, budget, key=lambda end: (end - start) * lengths[end - 1]))


def exclusive_segment_cumsum(values: torch.Tensor, segment: torch.Tensor, segments: int) -> torch.Tensor:
    """For (M,) ``values`` grouped by ascending ``segment`` ids in [0, segments): the sum of the values
    before each one in its segment (one cumulative sum in float64, so long batches lose no precision)."""
    if len(values) == 0:
        return values
    exclusive = torch.cumsum(values.double(), dim=0) - values.double()
    counts = torch.bincount(segment, minlength=segments)
    first = (torch.cumsum(counts, dim=0) - counts).clamp_max(len(values) - 1)  # each segment's first sample
    return (exclusive - exclusive[first][segment]).to(values.dtype)


class RadianceFieldError(ValueError):
    """A fit that cannot give a field: views with empty masks, a non-finite loss, a field left empty."""


def ray_entropy(weights: torch.Tensor, ray: torch.Tensor, rays: int) -> torch.Tensor:
    """WD's per-ray entropy of packed (M,) ``weights`` of samples on rays ``ray`` (R rays):
    H = −Σᵢ wᵢ log wᵢ − w_bg log w_bg, w_bg = 1 − Σᵢ wᵢ, every weight clamped at 10⁻⁶ (Lee et al. 2022)."""
    zeros = torch.zeros(rays, dtype=weights.dtype, device=weights.device)
    clamped = weights.clamp_min(1e-6)
    background = (1.0 - zeros.index_add(0, ray, weights)).clamp_min(1e-6)
    return -zeros.index_add(0, ray, clamped * clamped.log()) - background * background.log()


def activenerf_loss(rgb: torch.Tensor, target: torch.Tensor, variance: torch.Tensor) -> torch.Tensor:
    """ActiveNeRF's loss (Pan et al. 2022): mean(‖C − Ĉ‖² / 2β̄²) + ½ mean(log β̄²) over (R, 3) colours and
    (R,) rendered variances β̄² (clamped at 10⁻⁴, β_min², for rays with no sample)."""
    variance = variance.clamp_min(1e-4)
    return ((rgb - target).square().sum(dim=-1) / (2 * variance)).mean() + 0.5 * variance.log().mean()


#: ActiveNeRF's floor of the per-sample variance (Pan et al. 2022).
BETA_MIN = 0.01


def beta_squared(raw: torch.Tensor, beta_min: float = BETA_MIN) -> torch.Tensor:
    """ActiveNeRF's per-sample variance β² = softplus(raw) + β_min (Pan et al. 2022, β_min = 0.01)."""
    return F.softplus(raw) + beta_min


def hull_bounds(hull: torch.Tensor | None, half: float, device: torch.device) -> tuple[torch.Tensor, torch.Tensor]:
    """The (3,) world corners (x, y, z) of a hull's bounding box (its cells'), or the scene box's
    [−half, half]³ for no hull or an empty one."""
    if hull is None or not bool(hull.any()):
        corner = torch.full((3,), half, device=device)
        return -corner, corner
    index = hull.nonzero()  # (M, 3) as (z, y, x)
    size = 2 * half / hull.shape[0]
    low = (index.min(dim=0).values.flip(0).float()) * size - half
    high = (index.max(dim=0).values.flip(0).float() + 1) * size - half
    return low, high


#: Lattice voxels kept around the hull's bounding box in a field's block: trilinear corners of the
#: samples at its edge, and room for the total variation.
BLOCK_MARGIN = 2


def _block(hull: torch.Tensor | None, half: float, resolution: int, device: torch.device) -> tuple[list, list]:
    """The block of the resolution³ lattice that a field on ``hull`` needs: its first voxel (x, y, z)
    and its size (x, y, z). Every sample lies in the hull's bounding box, so every trilinear corner
    does in the block; the whole lattice without a hull."""
    if hull is None:
        return [0, 0, 0], [resolution] * 3
    low, high = hull_bounds(hull, half, device)
    scale = (resolution - 1) / (2 * half)
    first = ((low + half) * scale).floor().long() - BLOCK_MARGIN
    last = ((high + half) * scale).ceil().long() + BLOCK_MARGIN
    first, last = first.clamp(0, resolution - 1), last.clamp(0, resolution - 1)
    return first.tolist(), (last - first + 1).tolist()


def _lattice_points(offset: list[int], size: list[int], half: float, resolution: int,
                    device: torch.device) -> torch.Tensor:  # fmt: skip
    """(D·H·W, 3) world (x, y, z) positions of a block's lattice voxels, in its [z, y, x] flat order."""
    axes = [(torch.arange(n, device=device, dtype=torch.float32) + o) * (2 * half / (resolution - 1)) - half
            for o, n in zip(offset, size, strict=True)]  # fmt: skip
    z, y, x = torch.meshgrid(axes[2], axes[1], axes[0], indexing="ij")
    return torch.stack([x, y, z], dim=-1).reshape(-1, 3)


def _reblock(grid: torch.Tensor, offset: tuple[int, ...], new_offset: list[int], new_size: list[int]) -> torch.Tensor:
    """``grid`` (a block at ``offset`` of a lattice) moved onto the block ``new_offset`` / ``new_size`` of
    the same lattice: the voxels they share are copied, the new ones are zero (an untrained voxel)."""
    out = _channels_last(grid.new_zeros((1, grid.shape[1], *reversed(new_size))))
    source, target = [], []
    for axis in range(3):  # x, y, z: dims 4, 3, 2
        start = max(offset[axis], new_offset[axis])
        stop = min(offset[axis] + grid.shape[4 - axis], new_offset[axis] + new_size[axis])
        if stop <= start:
            return out
        source.append(slice(start - offset[axis], stop - offset[axis]))
        target.append(slice(start - new_offset[axis], stop - new_offset[axis]))
    out[:, :, target[2], target[1], target[0]] = grid[:, :, source[2], source[1], source[0]]
    return out


@torch.no_grad()
def _active_voxels(field: RadianceField) -> torch.Tensor:
    """(D·H·W,) bool: the voxels of the field's block that some sample inside the hull can reach, as a
    trilinear corner. A sample lies in a hull cell; a grid of points over each cell, no further apart
    than the lattice's spacing (its 8 corners when the cells are no larger), has among its corners
    every corner of every point of the cell. The whole block without a hull."""
    depth, height, width = field.grid.shape[2:]
    if field.hull is None:
        return torch.ones(depth * height * width, dtype=torch.bool, device=field.device)
    half, size = field.config.half_side, field.hull.shape[0]
    cell = 2 * half / size
    steps = max(1, math.ceil(cell / (2 * half / (field.resolution - 1))))
    fractions = torch.linspace(0.0, 1.0, steps + 1, device=field.device)
    offsets = torch.stack(torch.meshgrid(fractions, fractions, fractions, indexing="ij"), dim=-1).reshape(-1, 3)
    low = field.hull.nonzero().flip(1).float() * cell - half  # (M, 3) x, y, z lower corners of hull cells
    active = torch.zeros(depth * height * width, dtype=torch.bool, device=field.device)
    for start in range(0, len(low), 65_536):
        points = (low[start : start + 65_536, None] + offsets[None] * cell).reshape(-1, 3)
        index, _ = _corners(field._voxel_units(points), field.grid.shape[2:])
        active[index.reshape(-1)] = True
    return active


def voxel_centres(size: int, half: float, device: torch.device) -> torch.Tensor:
    """(size³, 3) world (x, y, z) centres of the cells of a size³ grid over the cube [−half, half]³, in
    [z, y, x] order (a hull grid's flat layout)."""
    centres = (torch.arange(size, device=device, dtype=torch.float32) + 0.5) / size * 2 * half - half
    z, y, x = torch.meshgrid(centres, centres, centres, indexing="ij")
    return torch.stack([x, y, z], dim=-1).reshape(-1, 3)


def carve_hull(views: Views, config: RadianceFieldConfig, device: torch.device) -> torch.Tensor:
    """(R_h, R_h, R_h) bool visual hull of the views' masks, indexed [z, y, x].

    A view votes a voxel centre out when it projects it inside its image onto a pixel whose alpha,
    dilated by one pixel (3×3 maximum), is below ``hull_alpha``; views that do not see it do not
    vote. The voxel is outside when at least ``hull_votes`` views, and at least ``hull_fraction`` of
    those that see it, vote it out (1 and 0: any one view, the classic hull). The result is dilated
    by one voxel, so that a surface between voxel centres is inside, and cut to the ball of radius
    ``half_side`` (the object, centred with bounding-box diagonal ``object_scale``, lies within half
    of it): the cones of few views meet in phantom volumes out to the box's corners.
    """
    size = config.hull_resolution
    points = voxel_centres(size, config.half_side, device)
    alpha = torch.as_tensor(views.rgba[..., 3], dtype=torch.float32, device=device)[:, None]
    dilated = F.max_pool2d(alpha, 3, stride=1, padding=1)[:, 0]  # (N, H, W)
    height, width = dilated.shape[1:]
    c2w = torch.as_tensor(views.c2w, dtype=torch.float32, device=device)
    k = torch.as_tensor(views.intrinsics, dtype=torch.float32, device=device)
    votes = torch.zeros(len(points), dtype=torch.int32, device=device)
    seen_by = torch.zeros(len(points), dtype=torch.int32, device=device)
    for index in range(len(views)):
        uv, depth = project_torch(points, c2w[index : index + 1], k)
        col, row = uv[0, :, 0].floor().long(), uv[0, :, 1].floor().long()
        seen = (depth[0] > 1e-6) & (col >= 0) & (col < width) & (row >= 0) & (row < height)
        background = torch.zeros_like(seen)
        background[seen] = dilated[index][row[seen], col[seen]] < config.hull_alpha
        votes += background
        seen_by += seen
    outside = (votes >= config.hull_votes) & (votes >= config.hull_fraction * seen_by)
    hull = (~outside).view(1, 1, size, size, size).float()
    ball = (points.norm(dim=-1) <= config.half_side).view(size, size, size)
    return (F.max_pool3d(hull, 3, stride=1, padding=1)[0, 0] > 0) & ball


class RadianceFieldBackbone:
    """The ``Backbone`` that trains a ``RadianceField`` on the chosen views (module docstring).

    ``fit(views)`` trains from scratch for ``iterations`` steps; ``fit(views, init=field)`` continues
    ``field`` for ``iterations_per_view`` steps per view added since it was trained. ``variance``
    trains ActiveNeRF's variance channel with its loss (``nerf_selectors``).
    """

    name = "radiance-field"
    needs_eval_views = False
    scores_itself = False

    def __init__(self, config: RadianceFieldConfig | None = None, variance: bool = False, **overrides: Any):
        self.config = dataclasses.replace(config or RadianceFieldConfig(), **overrides)
        self.variance = variance

    def fit(self, views: Views, init: RadianceField | None = None) -> RadianceField:
        config, device = self.config, torch.device(self.config.device)
        # Only colour, alpha and poses reach the field: the depth is dropped here, not merely unused.
        views = Views(views.c2w, views.rgba, np.full(views.depth.shape, np.inf, np.float32), views.intrinsics,
                      views.image)  # fmt: skip
        empty = [index for index in range(len(views)) if not (views.rgba[index, ..., 3] > 0).any()]
        if len(empty) == len(views):
            raise RadianceFieldError(f"radiance field on {len(views)} views: every view's mask is empty "
                                     "(alpha 0 everywhere); there is no object to reconstruct")  # fmt: skip
        hull = carve_hull(views, config, device) if config.hull else None
        if init is None:
            steps = config.iterations
            coarse_steps = int(config.coarse_fraction * steps) if config.coarse_resolution < config.resolution else 0
            resolution = config.coarse_resolution if coarse_steps else config.resolution
            offset, size = _block(hull, config.half_side, resolution, device)
            grid = _channels_last(torch.zeros((1, config.channels, *reversed(size)), device=device))
            variance = torch.zeros((1, 1, *grid.shape[2:]), device=device) if self.variance else None
            field = RadianceField(config, grid, hull, views, 0, variance, offset, resolution)
        else:
            added = max(0, len(views) - len(init.views))
            offset, size = _block(hull, config.half_side, init.resolution, device)
            grid = _reblock(init.grid.detach(), init.offset, offset, size)
            variance = None
            if self.variance:
                before = init.variance if init.variance is not None else torch.zeros_like(init.grid[:, :1])
                variance = _reblock(before.detach(), init.offset, offset, size)
            field = RadianceField(config, grid, hull, views, init.steps, variance, offset, init.resolution)
            steps, coarse_steps = added * config.iterations_per_view, 0
        generator = torch.Generator(device=device).manual_seed(config.seed + 7919 * field.steps)
        pixels = _training_pixels(views, device)
        if coarse_steps:
            self._train(field, _with_spans(field, pixels), coarse_steps, generator)
            _upsample(field, config.resolution)
            # Prune only a coarse field that has found the object: an empty one would empty the hull.
            if config.hull and config.prune_alpha > 0 and _leaves_empty_space(field, pixels):
                _prune(field, config.prune_alpha, config.prune_dilation)
        self._train(field, _with_spans(field, pixels), steps - coarse_steps, generator)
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
        active = field._active = _ActiveSet(field, _active_voxels(field))
        try:
            self._steps(field, active, pixels, steps, generator)
        finally:
            active.write_back()
            field._active = None

    def _steps(self, field: RadianceField, active: _ActiveSet, pixels: dict[str, torch.Tensor], steps: int,
               generator: torch.Generator) -> None:  # fmt: skip
        config, count = self.config, len(pixels["rgb"])
        rows = active.rows["grid"]
        # Adam on the active rows only: one kernel a step (9× faster than unfused on a CPU grid).
        optimizer = torch.optim.Adam(list(active.rows.values()), lr=config.lr, fused=True)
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

    @staticmethod
    def _name(field: RadianceField) -> str:
        return f"radiance field on {len(field.views)} views"


def _training_pixels(views: Views, device: torch.device) -> dict[str, torch.Tensor]:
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


def _with_spans(field: RadianceField, pixels: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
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
    offset, size = _block(field.hull, field.config.half_side, field.resolution, field.device)  # a smaller block
    field.grid = _reblock(field.grid, field.offset, offset, size)
    if field.variance is not None:
        field.variance = _reblock(field.variance, field.offset, offset, size)
    field.offset = tuple(offset)


def _channels_last(grid: torch.Tensor) -> torch.Tensor:
    """The grid stored with each voxel's channels side by side: ``trilinear``'s table is then a view."""
    return grid.contiguous(memory_format=torch.channels_last_3d)


@torch.no_grad()
def _upsample(field: RadianceField, resolution: int) -> None:
    """The field on the resolution³ lattice: its block there, each voxel the coarse field's trilinear
    value at its position (``F.interpolate(..., align_corners=True)`` of the whole lattice, on the block)."""
    offset, size = _block(field.hull, field.config.half_side, resolution, field.device)
    points = _lattice_points(offset, size, field.config.half_side, resolution, field.device)
    shape = tuple(reversed(size))

    def finer(grid: torch.Tensor) -> torch.Tensor:
        values = field._lookup(grid.detach(), points)  # (D·H·W, C) in [z, y, x] order
        return _channels_last(values.T.reshape(1, grid.shape[1], *shape))

    field.grid = finer(field.grid)
    if field.variance is not None:
        field.variance = finer(field.variance)
    field.offset, field.resolution = tuple(offset), resolution


def _higher_harmonics(rows: torch.Tensor) -> torch.Tensor:
    """The view of (K, 1 + 3·n) rows' colour coefficients above degree 0 (n > 1 per channel)."""
    per_channel = (rows.shape[1] - 1) // 3
    return rows[:, 1:].unflatten(1, (3, per_channel))[:, :, 1:]
