"""Single-view synthesis: from one input view, images of the object at other poses.

The ground-truth uncertainty maps of the NUM dataset measure how well a reconstruction made from
one image predicts the object at each anchor view. The paper uses Splatter-Image (one 3D Gaussian
per pixel, predicted by a network pretrained on ShapeNet); its weights cannot be fetched here.

The protocol (``Synthesizer``): ``synthesizer(view, target_c2w)`` takes one view
(``pun_lightning.views.Views`` of length 1: colour, alpha, depth, pose, intrinsics) and (T, 4, 4)
target poses with the same intrinsics, and returns (T, H, W, 3) float32 images composited on white,
in the input's colour space. A synthesizer is selected by class path in the data config
(``synthesizer``, a subclass of ``Synthesizer``, with ``synthesizer_args``), so a user with
Splatter-Image weights and a GPU can plug it in.

The default, ``DepthSplatSynthesizer``, un-projects the input's pixels with their true depth into
coloured points (one per pixel, the representation Splatter-Image predicts, but with true depth and
no learned prior) and renders them with a z-buffered splatting rasteriser. What the input view does
not see is simply missing (white), so the error at an anchor measures exactly what the view leaves
unknown, with none of a learned model's hallucination. This differs from the paper's labels, whose
errors also include the network's shape and colour prior; see docs/num_dataset.md.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
import torch

from pun_lightning.geometry import fill_silhouette_depth, pixel_centres, splat, unproject
from pun_lightning.views import Views


class Synthesizer(Protocol):
    """From one input view, (T, H, W, 3) images on white at (T, 4, 4) target poses.

    A synthesizer named in a data config subclasses this (``data_gen.config.load_class`` refuses other
    class paths, so that a config cannot name ``os.system``)."""

    def __call__(self, view: Views, target_c2w: np.ndarray) -> np.ndarray: ...


class DepthSplatSynthesizer(Synthesizer):
    """Z-buffered point splatting of the input view's pixels at their true depth.

    Each pixel with ``alpha > 0`` becomes a point carrying its straight colour and alpha. Pixels on the
    silhouette whose Z pass missed the object (``alpha > 0``, depth ``inf``) take the nearest depth of
    their 3×3 neighbourhood. In a target view a point covers a disc of radius
    ``footprint · (source pixel size at its depth) · f_target / z_target`` pixels, so the surface seen
    by the input has no holes at the distances of the anchor views. Per target pixel the nearest
    surface wins: among points within ``surface_thickness`` of the closest depth, the one projecting
    closest to the pixel centre. The result is ``α·rgb + (1 − α)`` (white background); at the input
    pose itself this reproduces the input image.

    Args:
        footprint: disc radius in source pixels (0.71 = half the pixel diagonal, plus margin).
        surface_thickness: depth tolerance (scene units) of the nearest-surface test.
        max_radius_px: cap on a disc's radius in target pixels.
        device: torch device for the rasteriser (``cpu``, ``cuda``).
    """

    def __init__(
        self, footprint: float = 0.85, surface_thickness: float = 0.02, max_radius_px: int = 3, device: str = "cpu"
    ):
        self.footprint = footprint
        self.surface_thickness = surface_thickness
        self.max_radius_px = max_radius_px
        self.device = torch.device(device)

    def points(self, view: Views) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(P, 3) world points, (P, 4) straight RGBA, (P,) source-pixel size at each point's depth."""
        if len(view) != 1:
            raise ValueError(f"single-view synthesis takes one view, got {len(view)}")
        rgba, c2w = view.rgba[0], view.c2w[0]
        alpha = rgba[..., 3]
        depth = fill_silhouette_depth(view.depth[0], alpha)
        rows, cols = np.nonzero((alpha > 0) & np.isfinite(depth))
        uv = pixel_centres(rows, cols)
        points = unproject(uv, depth[rows, cols], c2w, view.intrinsics)
        rgba = rgba[rows, cols]
        pixel_size = depth[rows, cols] / view.intrinsics[0, 0]
        as_tensor = lambda array: torch.as_tensor(np.ascontiguousarray(array), dtype=torch.float32, device=self.device)  # noqa: E731
        return as_tensor(points), as_tensor(rgba), as_tensor(pixel_size)

    def __call__(self, view: Views, target_c2w: np.ndarray) -> np.ndarray:
        height, width = view.depth.shape[1:]
        points, rgba, pixel_size = self.points(view)
        targets = np.asarray(target_c2w, np.float64).reshape(-1, 4, 4)
        targets = torch.as_tensor(targets, dtype=torch.float32, device=self.device)
        k = torch.as_tensor(view.intrinsics, dtype=torch.float32, device=self.device)
        image = splat(points, rgba, pixel_size * self.footprint, targets, k, height, width,
                      self.surface_thickness, self.max_radius_px)  # fmt: skip
        return image.cpu().numpy()
