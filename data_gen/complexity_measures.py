"""The six view-complexity measures of a render, as the NUM release names them (``generate``'s
``complexity: true``; docs/PROTOCOL.md §6 has the definitions and why).

The reference code computes none of them (it only reads the release's ``*_complexity.json``), so
they are defined here from the paper's supplement (PROTOCOL §6: Sobel and Canny on depth, Sobel,
histogram entropy and Laplacian on RGB), with scikit-image's filters, on one ground-truth render at
an anchor: its colour on white (× 255), its depth along −Z (``inf`` on the background) and the
normals of the surface that depth describes. "The object" is the pixels with finite depth, its
interior those whose 3×3 (depth) or 5×5 (normals) neighbourhood is object too, so that no filter
reads the background's infinite depth.

====================  ================================================================================
``normal_roughness``  mean over the interior of 1 − n·n̄, n the unit normal of the un-projected depth
                      (``np.gradient`` of the world points, crossed), n̄ the normalised 3×3 mean of n
``depth_grad_var``    variance over the interior of ``skimage.filters.sobel`` of the depth (world units)
``edge_density``      share of the image's pixels on ``skimage.feature.canny`` edges (σ 1) of the depth
                      scaled to [0, 1] over the object, the background at 1 (the far end)
``color_grad``        mean over the image and the 3 channels of ``skimage.filters.sobel`` of the colour
``color_entropy``     ``skimage.measure.shannon_entropy`` of the 8-bit colour's values (bits)
``laplacian_energy``  mean over the image and the 3 channels of the squared ``skimage.filters.laplace``
                      (3×3) of the colour (squared: the release's values, 10³ at 64 px, exceed what a
                      mean |Laplacian| of 0-255 colour can reach on a mostly white image)
====================  ================================================================================
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage
from skimage import feature, filters, measure

from pun_lightning.formats.shards import COMPLEXITY_MEASURES
from pun_lightning.geometry import pixel_centres, unproject
from pun_lightning.views import Views


def image_measures(on_white: np.ndarray) -> dict[str, float]:
    """``color_grad``, ``color_entropy`` and ``laplacian_energy`` of one (H, W, 3) float image in [0, 1]."""
    colour = np.clip(np.asarray(on_white, np.float64), 0.0, 1.0) * 255.0
    planes = [colour[..., channel] for channel in range(colour.shape[-1])]
    return {
        "color_grad": float(np.mean([filters.sobel(plane).mean() for plane in planes])),
        "color_entropy": float(measure.shannon_entropy(np.round(colour).astype(np.uint8))),
        "laplacian_energy": float(np.mean([np.square(filters.laplace(plane, ksize=3)).mean() for plane in planes])),
    }


def geometry_measures(depth: np.ndarray, c2w: np.ndarray, intrinsics: np.ndarray) -> dict[str, float]:
    """``normal_roughness``, ``depth_grad_var`` and ``edge_density`` of one (H, W) depth map (``inf`` on
    the background) seen from ``c2w`` with ``intrinsics``; 0 where the object has no pixel (no interior
    pixel, for the first two)."""
    depth = np.asarray(depth, np.float64)
    inside = np.isfinite(depth)
    filled = np.where(inside, depth, 0.0)
    interior = ndimage.binary_erosion(inside, np.ones((3, 3), bool))
    gradient = filters.sobel(filled)
    depth_grad_var = float(gradient[interior].var()) if interior.any() else 0.0
    edge_density = 0.0
    if inside.any():
        near, far = depth[inside].min(), depth[inside].max()
        scaled = np.where(inside, (filled - near) / max(far - near, 1e-12), 1.0)
        edge_density = float(feature.canny(scaled, sigma=1.0).mean())

    rows, cols = np.nonzero(inside)
    points = np.full((*depth.shape, 3), np.nan)
    if len(rows):
        points[rows, cols] = unproject(pixel_centres(rows, cols), depth[rows, cols], c2w, intrinsics)
    along_rows, along_cols = np.gradient(points, axis=(0, 1))
    normals = np.cross(along_cols, along_rows)
    normals /= np.linalg.norm(normals, axis=-1, keepdims=True).clip(1e-12)
    core = ndimage.binary_erosion(inside, np.ones((5, 5), bool))  # every normal of its 3×3 is defined
    roughness = 0.0
    if core.any():
        mean = np.stack([ndimage.uniform_filter(np.nan_to_num(normals[..., axis]), 3) for axis in range(3)], -1)
        mean /= np.linalg.norm(mean, axis=-1, keepdims=True).clip(1e-12)
        roughness = float((1.0 - np.sum(normals * mean, axis=-1))[core].mean())
    return {"normal_roughness": roughness, "depth_grad_var": depth_grad_var, "edge_density": edge_density}


def anchor_complexity(truth: Views) -> np.ndarray:
    """(6, K) float64 measures of the K renders of ``truth`` (one per anchor), rows in
    ``COMPLEXITY_MEASURES`` order: the shards' ``complexity`` member.

    The values of ``image_measures`` and ``geometry_measures`` of each render, to the bit
    (``tests/data_gen/test_complexity_measures.py``), computed on the K renders at once: the filters run
    on the stack with kernels one deep along it (``_stack_sobel``), which does each image's arithmetic
    in its order; only Canny, the entropy and the reductions over each image's own pixels go one by one."""
    colour = np.clip(np.asarray(truth.on_white, np.float64), 0.0, 1.0) * 255.0  # composited once, not K times
    count, height, width = colour.shape[:3]
    planes = np.moveaxis(colour, -1, 1).reshape(count * 3, height, width)
    color_grad = _stack_sobel(planes).reshape(count, 3, -1).mean(axis=2)
    laplacian = ndimage.convolve(planes, _LAPLACE[None], mode="reflect")
    laplacian_energy = np.square(laplacian).reshape(count, 3, -1).mean(axis=2)
    entropy = [_entropy(np.round(colour[index]).astype(np.uint8)) for index in range(count)]
    geometry = _stack_geometry(np.asarray(truth.depth, np.float64), truth.c2w, truth.intrinsics)
    values = {"color_grad": [float(np.mean(row)) for row in color_grad], "color_entropy": entropy,
              "laplacian_energy": [float(np.mean(row)) for row in laplacian_energy], **geometry}  # fmt: skip
    return np.asarray([values[name] for name in COMPLEXITY_MEASURES], np.float64).reshape(6, count)


#: skimage's Sobel weights (``skimage.filters.edges``) and its 3×3 Laplacian (``skimage.restoration.uft``).
_SOBEL_SMOOTH, _SOBEL_EDGE = np.array([0.25, 0.5, 0.25]), np.array([1.0, 0.0, -1.0])
_LAPLACE = np.array([[0.0, -1.0, 0.0], [-1.0, 4.0, -1.0], [0.0, -1.0, 0.0]])


def _stack_sobel(images: np.ndarray) -> np.ndarray:
    """``skimage.filters.sobel`` of each (H, W) image of a (K, H, W) float64 stack (its magnitude: the root
    of the mean of the two axes' squares), with kernels one deep along the stack."""
    output = np.zeros(images.shape, images.dtype)
    for edge_axis, smooth_axis in ((1, 2), (2, 1)):
        kernel = _SOBEL_EDGE.reshape([3 if axis == edge_axis else 1 for axis in range(3)])
        kernel = kernel * _SOBEL_SMOOTH.reshape([3 if axis == smooth_axis else 1 for axis in range(3)])
        along = ndimage.convolve(images, kernel, mode="reflect")
        along *= along
        output += along
    return np.sqrt(output) / np.sqrt(2, dtype=output.dtype)


def _entropy(values: np.ndarray) -> float:
    """``skimage.measure.shannon_entropy`` of 8-bit values (bits): the entropy of their counts."""
    from scipy.stats import entropy

    counts = np.bincount(values.reshape(-1), minlength=256)
    return float(entropy(counts[counts > 0], base=2))


def _stack_geometry(depth: np.ndarray, c2w: np.ndarray, intrinsics: np.ndarray) -> dict[str, list[float]]:
    """``geometry_measures`` of each (H, W) depth map of a (K, H, W) stack, as lists over the K."""
    inside = np.isfinite(depth)
    filled = np.where(inside, depth, 0.0)
    interior = ndimage.binary_erosion(inside, np.ones((1, 3, 3), bool))
    gradient = _stack_sobel(filled)
    core = ndimage.binary_erosion(inside, np.ones((1, 5, 5), bool))
    points = np.full((*depth.shape, 3), np.nan)
    values: dict[str, list[float]] = {"normal_roughness": [], "depth_grad_var": [], "edge_density": []}
    for index in range(len(depth)):
        seen = inside[index]
        values["depth_grad_var"].append(float(gradient[index][interior[index]].var()) if interior[index].any()
                                        else 0.0)  # fmt: skip
        edge_density = 0.0
        if seen.any():
            near, far = depth[index][seen].min(), depth[index][seen].max()
            scaled = np.where(seen, (filled[index] - near) / max(far - near, 1e-12), 1.0)
            edge_density = float(feature.canny(scaled, sigma=1.0).mean())
            rows, cols = np.nonzero(seen)
            points[index, rows, cols] = unproject(pixel_centres(rows, cols), depth[index][rows, cols], c2w[index],
                                                  intrinsics)  # fmt: skip
        values["edge_density"].append(edge_density)
    along_rows, along_cols = np.gradient(points, axis=(1, 2))
    normals = np.cross(along_cols, along_rows)
    normals /= np.linalg.norm(normals, axis=-1, keepdims=True).clip(1e-12)
    mean = np.stack([ndimage.uniform_filter(np.nan_to_num(normals[..., axis]), (1, 3, 3)) for axis in range(3)], -1)
    mean /= np.linalg.norm(mean, axis=-1, keepdims=True).clip(1e-12)
    rough = 1.0 - np.sum(normals * mean, axis=-1)
    values["normal_roughness"] = [float(rough[index][core[index]].mean()) if core[index].any() else 0.0
                                  for index in range(len(depth))]  # fmt: skip
    return values
