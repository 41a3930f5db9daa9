"""Point splatting and depth neighbourhoods: rendering coloured points with a z-buffer, in torch.

Shared by the NUM labels' single-view synthesis (``data_gen.synthesize``) and the fused-point
reconstruction backbone (``pun_lightning.avs.scoring``). Cameras follow ``cameras`` (OpenGL poses,
pixel centres at half-integers, depth along −Z).
"""

from __future__ import annotations

import numpy as np
import torch

from pun_lightning.geometry.cameras import project_torch


def depth_neighbourhood(depth: np.ndarray) -> np.ndarray:
    """(9, H, W): every pixel's 3×3 neighbourhood of depths (``inf`` outside the image)."""
    padded = np.pad(depth, 1, constant_values=np.inf)
    height, width = depth.shape
    return np.stack([padded[dr : dr + height, dc : dc + width] for dr in range(3) for dc in range(3)])


def fill_silhouette_depth(depth: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """Give covered pixels without a Z sample the minimum finite depth of their 3×3 neighbourhood."""
    nearest = depth_neighbourhood(depth).min(axis=0)
    return np.where(np.isinf(depth) & (alpha > 0), nearest, depth)


def splat(
    points: torch.Tensor,
    rgba: torch.Tensor,
    radius_world: torch.Tensor,
    c2w: torch.Tensor,
    intrinsics: torch.Tensor,
    height: int,
    width: int,
    surface_thickness: float = 0.02,
    max_radius_px: int = 3,
    return_hit: bool = False,
    priority: torch.Tensor | None = None,
) -> torch.Tensor | tuple[torch.Tensor, torch.Tensor]:
    """Render coloured points as discs with a z-buffer, vectorised over points and views.

    Args:
        points: (P, 3) world points.
        rgba: (P, 4) straight colour and alpha.
        radius_world: (P,) disc radius in scene units.
        c2w: (T, 4, 4) target poses; intrinsics: (3, 3).
        height, width: target image size.
        priority: optional (T, P) values in [0, 1]; among a pixel's nearest-surface points the lowest
            priority wins, then the one closest to the pixel centre (default: closest only).

    Returns:
        (T, H, W, 3) images composited on white; with ``return_hit`` also the (T, H, W) depth of the
        nearest disc per pixel (``inf`` where none covers it).
    """
    views = c2w.shape[0]
    uv, depth = project_torch(points, c2w, intrinsics)  # (T, P, 2), (T, P)
    in_front = depth > 1e-6
    safe_depth = torch.where(in_front, depth, torch.ones_like(depth))
    u, v = uv[..., 0], uv[..., 1]
    radius_px = (radius_world[None] * intrinsics[0, 0] / safe_depth).clamp(max=float(max_radius_px))

    # Candidates (pixel, depth, squared distance to the pixel centre, point) per disc. Points are
    # grouped by the reach their largest disc needs, so that most use only the 3×3 neighbourhood.
    pixels = views * height * width
    reach_needed = torch.ceil(radius_px.amax(dim=0)).clamp_(1, max_radius_px).long()  # (P,)
    parts = [
        _disc_candidates(
            u, v, depth, radius_px, in_front, (reach_needed == reach).nonzero()[:, 0], reach, height, width
        )
        for reach in torch.unique(reach_needed).tolist()
    ]
    flat_pixel, candidate_depth, distance2, point_index = (torch.cat(column) for column in zip(*parts, strict=True))

    nearest = torch.full((pixels + 1,), float("inf"), device=points.device)
    nearest.scatter_reduce_(0, flat_pixel, candidate_depth, reduce="amin")
    on_surface = candidate_depth <= nearest[flat_pixel] + surface_thickness
    # Among the nearest surface's points, the one closest to the pixel centre: pack (distance, index)
    # into one int64 so a single scatter-min picks both.
    never = torch.iinfo(torch.int64).max
    if priority is None:
        key = (distance2 * 1e6).long().clamp_(max=2**30) * (2**31) + point_index
    else:  # 10 bits of priority, 20 of distance, 31 of point index
        rank = (priority.reshape(-1)[(flat_pixel // (height * width)).clamp_(max=views - 1) * points.shape[0]
                                     + point_index] * 1023).long().clamp_(0, 1023)  # fmt: skip
        key = (rank * 2**20 + (distance2 * 1e5).long().clamp_(max=2**20 - 1)) * (2**31) + point_index
    key = torch.where(on_surface, key, never)
    best = torch.full((pixels + 1,), never, dtype=torch.int64, device=points.device)
    best.scatter_reduce_(0, flat_pixel, key, reduce="amin")
    best = best[:pixels]
    hit = best != never
    chosen = rgba[best[hit] % (2**31)]
    image = torch.ones((pixels, 3), device=points.device)
    image[hit] = chosen[:, :3] * chosen[:, 3:4] + (1.0 - chosen[:, 3:4])
    image = image.reshape(views, height, width, 3)
    return (image, nearest[:pixels].reshape(views, height, width)) if return_hit else image


def _disc_candidates(
    u: torch.Tensor,
    v: torch.Tensor,
    depth: torch.Tensor,
    radius_px: torch.Tensor,
    in_front: torch.Tensor,
    point_ids: torch.Tensor,
    reach: int,
    height: int,
    width: int,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """Pixels within ``(2·reach + 1)²`` of the points ``point_ids`` that their discs cover.

    Returns flat pixel indices into (T·H·W + 1) (uncovered candidates point at the extra last slot,
    cheaper than compacting them out), depths, squared distances to the pixel centre and point ids.
    """
    views = u.shape[0]
    u, v, depth, radius_px, in_front = (tensor[:, point_ids] for tensor in (u, v, depth, radius_px, in_front))
    offsets = torch.arange(-reach, reach + 1, device=u.device, dtype=torch.float32)
    dy, dx = torch.meshgrid(offsets, offsets, indexing="ij")
    col = torch.floor(u)[..., None] + dx.reshape(-1)  # (T, P, O)
    row = torch.floor(v)[..., None] + dy.reshape(-1)
    distance2 = (col + 0.5 - u[..., None]).square_() + (row + 0.5 - v[..., None]).square_()
    covered = (
        in_front[..., None]
        & (distance2 <= radius_px[..., None].square() + 0.25)  # +0.25: a disc always covers its own pixel
        & (col >= 0) & (col < width) & (row >= 0) & (row < height)
    )  # fmt: skip
    view_base = (torch.arange(views, device=u.device, dtype=torch.float32) * (height * width))[:, None, None]
    flat_pixel = torch.where(covered, view_base + row * width + col, float(views * height * width)).long()
    ids = point_ids[None, :, None].expand_as(col)
    return flat_pixel.reshape(-1), depth[..., None].expand_as(col).reshape(-1), distance2.reshape(-1), ids.reshape(-1)
