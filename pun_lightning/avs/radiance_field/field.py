"""The field: a voxel grid of density and spherical-harmonic colour, its ray marching and its
rendered maps (RGB, opacity, depth, weight entropy, variance), and the retraining baselines' losses."""

from __future__ import annotations

import math

import numpy as np
import torch
import torch.nn.functional as F

from pun_lightning.avs.radiance_field.field_config import RadianceFieldConfig
from pun_lightning.avs.radiance_field.hull import hull_bounds
from pun_lightning.avs.radiance_field.sampling import (
    Trilinear,
    channels_table,
    chunk_end,
    corners,
    exclusive_segment_cumsum,
    prefix_lengths,
    take_rows,
    trilinear,
)
from pun_lightning.geometry import camera_rays_torch
from pun_lightning.views import Views

_SH_C0, _SH_C1 = 0.28209479177387814, 0.4886025119029199
_SH_C2 = (1.0925484305920792, -1.0925484305920792, 0.31539156525252005, -1.0925484305920792, 0.5462742152960396)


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
        # and a margin (``hull_block``): no sample lies outside it, so the voxels beyond it are never read.
        self.grid = grid
        self.offset = tuple(int(value) for value in offset)
        self.resolution = grid.shape[-1] if resolution is None else resolution
        self.hull = hull  # (R_h, R_h, R_h) bool, or None: the whole box
        self.views = views
        self.steps = steps  # Adam steps so far, from scratch and warm starts together
        self.variance = variance  # (1, 1, D, H, W) raw ActiveNeRF variance channel on the same block, or None
        self._points: np.ndarray | None = None
        self._box: tuple[torch.Tensor, torch.Tensor] | None = None
        self._active: ActiveSet | None = None  # while training: the voxels that Adam updates (``ActiveSet``)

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
            stop = chunk_end(lengths, start, 2_000_000)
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
    def samples(self, origins: torch.Tensor, directions: torch.Tensor, generator: torch.Generator | None,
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
        n = prefix_lengths(near, far, jitter, step, count)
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
        ray, t, points, step = self.samples(origins, directions, generator, spans)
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
        ray, _, points, step = self.samples(origins, directions, None, (near, torch.maximum(far, near)))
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


class ActiveSet:
    """The voxels of a field's block that training updates: those within reach of the hull (every
    trilinear corner of every sample, ``active_voxels``). Adam steps their rows only, (K, C) leaves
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
        self.rows = {name: channels_table(grid)[self.index].clone().requires_grad_(True)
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
        index, weights = corners(points, self.size)
        return Trilinear.apply(padded, take_rows(self.remap, index), weights)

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
            channels_table(grid)[self.index] = rows.detach()


@torch.no_grad()
def active_voxels(field: RadianceField) -> torch.Tensor:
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
        index, _ = corners(field._voxel_units(points), field.grid.shape[2:])
        active[index.reshape(-1)] = True
    return active
