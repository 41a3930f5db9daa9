"""The fused-point reconstruction backbone: the chosen views' RGB-D fused into one coloured point set.

One point per covered pixel (the un-projection of the NUM labels' synthesis), rendered with the same
z-buffered disc splatting (``pun_lightning.geometry.splatting``) and carved by the views' silhouettes.
Fast and deterministic; it saturates with many views (studies/backbones/README.md compares it with the radiance field).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch

from pun_lightning.geometry import (
    depth_neighbourhood,
    fill_silhouette_depth,
    pixel_centres,
    project_torch,
    splat,
    unproject,
    unproject_torch,
)
from pun_lightning.views import Views


@dataclasses.dataclass(frozen=True)
class FusedPointsConfig:
    """Settings of the fused-point backbone.

    Attributes:
        footprint: disc radius in source pixels (the labels' ``DepthSplatSynthesizer`` uses 0.85
            for one view; with many views the discs overlap anyway, and larger discs widen silhouettes).
        surface_thickness, max_radius_px: the splatting settings (``pun_lightning.geometry.splat``).
        min_alpha: coverage a pixel needs to become a point.
        edge_slope: the depth range of a 3×3 neighbourhood, in pixel footprints, that marks a depth edge.
        carve: clear rendered pixels outside the input views' visual hull (``FusedPointCloud``).
    """

    footprint: float = 0.6
    surface_thickness: float = 0.02
    max_radius_px: int = 3
    min_alpha: float = 0.99
    edge_slope: float = 8.0
    carve: bool = True


@dataclasses.dataclass
class FusedPointCloud:
    """Coloured points of fused RGB-D views in two layers, rendered by disc splatting and carved by the
    input silhouettes.

    ``xyz``/``rgba``/``radius`` are the reliable points (fully covered, off depth edges); the
    ``edge_*`` layer holds the silhouette and depth-edge pixels, drawn only where no reliable point
    lands, so they fill the outline without floating in front of surfaces seen by other views.
    Among the points of the nearest surface at a pixel, those seen from the input direction closest to
    the target's win (``source``: each point's input view direction). A disc reaches up to its radius
    past the object's outline; a rendered pixel is cleared to white (outside the visual hull) when
    some input view sees background (bilinear ``alpha < carve_alpha``) along the whole ray segment
    within ``carve_depth_slack`` of the drawn depth. A disc's depth is not the surface's at the pixel
    centre; testing that single point cleared surfaces that one input sees at a grazing angle (they
    project onto its outline), punching holes that grew with the number of views.
    """

    xyz: torch.Tensor
    rgba: torch.Tensor
    radius: torch.Tensor
    edge_xyz: torch.Tensor
    edge_rgba: torch.Tensor
    edge_radius: torch.Tensor
    source: torch.Tensor | None = None
    edge_source: torch.Tensor | None = None
    inputs: Views | None = None
    surface_thickness: float = 0.02
    max_radius_px: int = 3
    carve_alpha: float = 0.1
    carve_depth_slack: float = 0.02
    carve_batch: int = 2_000_000
    views_per_batch: int = 8

    def _layer(self, xyz, rgba, radius, source, poses, k, height, width):
        if len(xyz) == 0:
            return torch.ones((len(poses), height, width, 3)), torch.full((len(poses), height, width), torch.inf)
        # Prefer points seen from directions close to the target's (exact at an input pose; view-dependent
        # shading comes from the nearest input), as image-based renderers do.
        target = poses[:, :3, 3] / poses[:, :3, 3].norm(dim=-1, keepdim=True)
        priority = (1.0 - target @ source.T) / 2.0  # (T, P) in [0, 1]
        return splat(xyz, rgba, radius, poses, k, height, width, self.surface_thickness, self.max_radius_px,
                     return_hit=True, priority=priority)  # fmt: skip

    def render(self, c2w: np.ndarray, intrinsics: np.ndarray, height: int, width: int) -> np.ndarray:
        k = torch.as_tensor(intrinsics, dtype=torch.float32)
        images = []
        for poses in torch.as_tensor(np.asarray(c2w), dtype=torch.float32).split(self.views_per_batch):
            image, depth = self._layer(self.xyz, self.rgba, self.radius, self.source, poses, k, height, width)
            if len(self.edge_xyz):
                edge, edge_depth = self._layer(self.edge_xyz, self.edge_rgba, self.edge_radius, self.edge_source,
                                               poses, k, height, width)  # fmt: skip
                hit = torch.isfinite(depth)
                image = torch.where(hit[..., None], image, edge)
                depth = torch.where(hit, depth, edge_depth)
            if self.inputs is not None:
                image = self._carve(image, depth, poses, k)
            images.append(image)
        return torch.cat(images).numpy()

    def _carve(self, image: torch.Tensor, depth: torch.Tensor, poses: torch.Tensor, k: torch.Tensor) -> torch.Tensor:
        index = torch.nonzero(torch.isfinite(depth))  # (M, 3): view, row, col
        if len(index) == 0:
            return image
        z = depth[index[:, 0], index[:, 1], index[:, 2]]
        pose = poses[index[:, 0]]
        centre_px = pixel_centres(index[:, 1], index[:, 2]).to(z.dtype)
        # The ray segment around the drawn depth: a disc's depth is not the surface's at the pixel centre.
        offsets = (-self.carve_depth_slack, 0.0, self.carve_depth_slack)
        inputs = self.inputs
        input_c2w = torch.as_tensor(inputs.c2w, dtype=torch.float32)
        input_k = torch.as_tensor(inputs.intrinsics, dtype=torch.float32)
        alpha = torch.as_tensor(inputs.rgba[..., 3], dtype=torch.float32)[:, None]  # (N, 1, h, w)
        in_h, in_w = alpha.shape[2:]
        outside = torch.zeros(len(z), dtype=torch.bool)
        chunk = max(1, self.carve_batch // (len(alpha) * len(offsets)))  # pixels per batch: bounded memory
        for part in torch.arange(len(z)).split(chunk):
            samples = torch.cat(
                [unproject_torch(centre_px[part], z[part] + offset, pose[part], k) for offset in offsets]
            )
            uv, sample_depth = project_torch(samples, input_c2w, input_k)  # (N, S·m, 2), (N, S·m)
            u, v = uv[..., 0], uv[..., 1]
            inside = (sample_depth > 1e-6) & (u >= 0) & (u < in_w) & (v >= 0) & (v < in_h)
            grid = torch.stack([u / in_w * 2 - 1, v / in_h * 2 - 1], dim=-1)[:, None]  # (N, 1, S·m, 2), bilinear
            seen_alpha = torch.nn.functional.grid_sample(alpha, grid, align_corners=False,
                                                         padding_mode="border")[:, 0, 0]  # fmt: skip
            background = (inside & (seen_alpha < self.carve_alpha)).view(len(alpha), len(offsets), len(part))
            outside[part] = background.all(dim=1).any(dim=0)  # some input sees background along the whole segment
        carved = index[outside]
        image = image.clone()
        image[carved[:, 0], carved[:, 1], carved[:, 2]] = 1.0
        return image

    def points(self) -> np.ndarray:
        """The reliable points (edge pixels are left out of the mesh metrics)."""
        return self.xyz.numpy().astype(np.float64)


class FusedPoints:
    """The CPU reconstruction backbone: fuse the views' RGB-D, splat at the evaluation poses.

    Every pixel that is fully covered (``alpha ≥ min_alpha``) and not on a depth edge (its 3×3
    neighbourhood's depth range is below ``edge_slope`` pixel footprints at its depth, i.e. the
    surface there is not steeper than about atan(edge_slope / 2) to the view) becomes a point with that pixel's colour.
    Silhouette and depth-edge pixels go to a second layer (``FusedPointCloud``): their colour mixes two
    surfaces and their Z sample belongs to one of them, so from another viewpoint they would float in
    front of the surface; they only fill pixels no reliable point reaches.

    Args:
        config: the settings (``FusedPointsConfig``); ``overrides`` change some of them.
    """

    name = "fused-points"
    needs_eval_views = False
    scores_itself = False

    def __init__(self, config: FusedPointsConfig | None = None, **overrides):
        self.config = dataclasses.replace(config or FusedPointsConfig(), **overrides)

    def view_points(self, rgba: np.ndarray, depth: np.ndarray, c2w: np.ndarray, k: np.ndarray):
        """Points of one view: ``(xyz, rgba, pixel size)`` of the reliable pixels and of the edge pixels."""
        window = depth_neighbourhood(depth)
        with np.errstate(invalid="ignore"):
            flat = (window.max(axis=0) - window.min(axis=0)) < self.config.edge_slope * depth / k[0, 0]
        reliable = (rgba[..., 3] >= self.config.min_alpha) & np.isfinite(depth) & flat
        filled = fill_silhouette_depth(depth, rgba[..., 3])
        edge = ~reliable & (rgba[..., 3] > 0) & np.isfinite(filled)

        def points(mask):
            rows, cols = np.nonzero(mask)
            uv = pixel_centres(rows, cols)
            return unproject(uv, filled[rows, cols], c2w, k), rgba[rows, cols], filled[rows, cols] / k[0, 0]

        return points(reliable), points(edge)

    def fit(self, views: Views) -> FusedPointCloud:
        layers = [self.view_points(views.rgba[i], views.depth[i], views.c2w[i], views.intrinsics)
                  for i in range(len(views))]  # fmt: skip

        directions = views.directions

        def stack(layer: int):
            columns = [torch.as_tensor(np.concatenate(column), dtype=torch.float32)
                       for column in zip(*(parts[layer] for parts in layers), strict=True)]  # fmt: skip
            source = np.concatenate([np.repeat(directions[i : i + 1], len(parts[layer][0]), axis=0)
                                     for i, parts in enumerate(layers)])  # fmt: skip
            return (*columns, torch.as_tensor(source, dtype=torch.float32))

        (xyz, rgba, pixel, source), (edge_xyz, edge_rgba, edge_pixel, edge_source) = stack(0), stack(1)
        config = self.config
        return FusedPointCloud(xyz, rgba, pixel * config.footprint, edge_xyz, edge_rgba, edge_pixel * config.footprint,
                               source, edge_source, views if config.carve else None, config.surface_thickness,
                               config.max_radius_px)  # fmt: skip
