"""Empty space: the visual hull carved from the views' masks, cut to the scene's ball, and the block
of the lattice around it that holds the grid."""

from __future__ import annotations

import torch
import torch.nn.functional as F

from pun_lightning.avs.radiance_field.field_config import RadianceFieldConfig
from pun_lightning.avs.radiance_field.sampling import channels_last
from pun_lightning.geometry import project_torch
from pun_lightning.views import Views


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


def hull_block(hull: torch.Tensor | None, half: float, resolution: int, device: torch.device) -> tuple[list, list]:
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


def lattice_points(offset: list[int], size: list[int], half: float, resolution: int,
                    device: torch.device) -> torch.Tensor:  # fmt: skip
    """(D·H·W, 3) world (x, y, z) positions of a block's lattice voxels, in its [z, y, x] flat order."""
    axes = [(torch.arange(n, device=device, dtype=torch.float32) + o) * (2 * half / (resolution - 1)) - half
            for o, n in zip(offset, size, strict=True)]  # fmt: skip
    z, y, x = torch.meshgrid(axes[2], axes[1], axes[0], indexing="ij")
    return torch.stack([x, y, z], dim=-1).reshape(-1, 3)


def reblock(grid: torch.Tensor, offset: tuple[int, ...], new_offset: list[int], new_size: list[int]) -> torch.Tensor:
    """``grid`` (a block at ``offset`` of a lattice) moved onto the block ``new_offset`` / ``new_size`` of
    the same lattice: the voxels they share are copied, the new ones are zero (an untrained voxel)."""
    out = channels_last(grid.new_zeros((1, grid.shape[1], *reversed(new_size))))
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
