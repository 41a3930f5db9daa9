"""The grid's lookups: trilinear interpolation from a channels-last table (with its own backward),
the active voxels that training touches, and the packed-sample bookkeeping (prefix lengths, segment sums)."""

from __future__ import annotations

import bisect

import torch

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
        return Trilinear.apply(table, *corners(points, size))
    parts = [_gather(table, *corners(points[start : start + _LOOKUP_CHUNK], size))
             for start in range(0, len(points), _LOOKUP_CHUNK)]  # fmt: skip
    return torch.cat(parts) if parts else table.new_zeros((0, channels))


def corners(points: torch.Tensor, size: torch.Size) -> tuple[torch.Tensor, torch.Tensor]:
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
    1.3× (``benchmarks/radiance_field_profile.py``, ``benchmarks/radiance_field_ab.py``;
    studies/scorer_settings/README.md)."""
    return table.index_select(0, index.reshape(-1)).view(*index.shape, *table.shape[1:])


def _gather(table: torch.Tensor, index: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
    return torch.bmm(weights[:, None, :], take_rows(table, index)).squeeze(1)


class Trilinear(torch.autograd.Function):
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


def channels_table(grid: torch.Tensor) -> torch.Tensor:
    """(D·H·W, C) rows of a channels-last (1, C, D, H, W) grid, a view of it."""
    table = grid.permute(0, 2, 3, 4, 1).reshape(-1, grid.shape[1])
    if table.data_ptr() != grid.data_ptr() or not table.is_contiguous():
        raise ValueError("the field's grid must be stored channels-last (torch.channels_last_3d)")
    return table


def prefix_lengths(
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


def chunk_end(lengths: list[int], start: int, budget: int) -> int:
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


def channels_last(grid: torch.Tensor) -> torch.Tensor:
    """The grid stored with each voxel's channels side by side: ``trilinear``'s table is then a view."""
    return grid.contiguous(memory_format=torch.channels_last_3d)
