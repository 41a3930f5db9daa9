"""Scoring a set of views (PROTOCOL §5): coverage, a reconstruction's images, and its surface.

- **Coverage** (``Coverage``; depends only on the views): every pixel of every selected view casts a
  ray at the object's mesh (Embree, through ``embreex``); ``vis`` is the fraction of mesh faces hit
  by at least one ray, ``vis_a`` the same weighted by face area. Faces no camera outside the object
  can see (interiors of intersecting parts) count as unseen, as in the paper.
- **Reconstruction** (``Backbone`` protocol: ``fit(views) -> Reconstruction`` with ``render`` and
  ``points``). The built-in ``FusedPoints`` fuses the views' RGB-D into one coloured point set (one
  point per covered pixel, the un-projection of the NUM labels' synthesis) and renders it with the
  same z-buffered disc splatting (``pun_lightning.geometry.splatting``). ``RadianceFieldBackbone``
  (``pun_lightning.avs.radiance_field``) trains a voxel radiance field from scratch on the views'
  colour and alpha only. ``NerfstudioBackbone`` (``pun_lightning.avs.nerfstudio``) runs an external
  nerfstudio (``ns-train``, then ``ns-eval``, whose scores it reads back); ``make_backbone`` picks
  one by name.
- **Image metrics** at the 40 evaluation views against their renders: PSNR, SSIM, MSE (and LPIPS
  with local weights), per view, then averaged (``pun_lightning.metrics.ImageMetrics``); and
  ``psnr_pooled``, the reference's PSNR: of the MSE averaged over the 40 views.
- **Mesh metrics** (iMAP / NICE-SLAM): ``acc`` = mean distance from reconstruction points to points
  sampled on the true surface, ``comp`` = mean distance the other way, ``cr`` = fraction of true
  surface points within ``cr_threshold`` times the mesh's bounding-box diagonal (0.01: 0.02 world
  units at the default object scale 2) of the reconstruction. Acc and comp are in world units.
  Lower is better for acc and comp; higher for everything else (``HIGHER_IS_BETTER``).
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Protocol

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
from pun_lightning.metrics import HIGHER_IS_CERTAIN, ImageMetrics
from pun_lightning.timing import Stopwatch
from pun_lightning.views import Views

#: Direction of every score (True: higher is better); image metrics take theirs from ``pun_lightning.metrics``.
HIGHER_IS_BETTER = {**HIGHER_IS_CERTAIN, "psnr_pooled": True, "lpips_alex": False, "acc": False, "comp": False,
                    "cr": True, "vis": True, "vis_a": True}  # fmt: skip
#: Column order of the paper's table, each reference convention beside this project's: ``psnr`` (mean of
#: per-view PSNR) then ``psnr_pooled`` (the reference's), ``lpips`` (VGG) then ``lpips_alex`` (the reference's).
TABLE_COLUMNS = ("psnr", "psnr_pooled", "ssim", "lpips", "lpips_alex", "mse", "acc", "comp", "cr", "vis", "vis_a")
#: What each column is, for the notes under the tables.
COLUMN_NOTES = {
    "psnr": "mean over the 40 views of per-view PSNR",
    "psnr_pooled": "PSNR of the MSE pooled over the 40 views (the reference's)",
    "lpips": "LPIPS-VGG (the labels' network)",
    "lpips_alex": "LPIPS-AlexNet (the reference's evaluation)",
    "cr": "surface points within 0.01 of the object's diagonal",
}


def sample_surface(vertices: np.ndarray, faces: np.ndarray, count: int, seed: int = 0) -> np.ndarray:
    """(count, 3) points uniformly distributed over the mesh surface (area-weighted, seeded)."""
    triangles = np.asarray(vertices, np.float64)[np.asarray(faces)]
    area = 0.5 * np.linalg.norm(np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0]), axis=1)
    if area.sum() <= 0:
        raise ValueError("the mesh has no surface area")
    rng = np.random.default_rng(seed)
    chosen = rng.choice(len(triangles), size=count, p=area / area.sum())
    r1, r2 = rng.random(count), rng.random(count)
    s = np.sqrt(r1)
    a, b, c = triangles[chosen, 0], triangles[chosen, 1], triangles[chosen, 2]
    return (1 - s)[:, None] * a + (s * (1 - r2))[:, None] * b + (s * r2)[:, None] * c


def nearest_distances(source: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(N,) distance from each source point to its nearest target point (k-d tree)."""
    from scipy.spatial import cKDTree

    return cKDTree(target).query(source, k=1)[0]


def surface_metrics(points: np.ndarray, surface: np.ndarray, cr_threshold: float = 0.01) -> dict[str, float]:
    """Acc, Comp and CR of reconstruction ``points`` against ``surface`` samples (module docstring)."""
    if len(points) == 0:
        return {"acc": float("nan"), "comp": float("nan"), "cr": 0.0}
    to_truth = nearest_distances(points, surface)
    to_reconstruction = nearest_distances(surface, points)
    return {"acc": float(to_truth.mean()), "comp": float(to_reconstruction.mean()),
            "cr": float((to_reconstruction < cr_threshold).mean())}  # fmt: skip


def camera_rays(c2w: np.ndarray, intrinsics: np.ndarray, height: int, width: int) -> tuple[np.ndarray, np.ndarray]:
    """Origins and unit directions of the rays through every pixel centre: (H·W, 3) each."""
    directions = _camera_frame_rays(np.asarray(intrinsics, np.float64).tobytes(), height, width) @ c2w[:3, :3].T
    return np.broadcast_to(c2w[:3, 3], directions.shape), directions


@functools.lru_cache(maxsize=8)
def _camera_frame_rays(intrinsics_bytes: bytes, height: int, width: int) -> np.ndarray:
    """(H·W, 3) unit ray directions in the camera frame (OpenGL: looking down −Z, +Y up), per intrinsics."""
    k = np.frombuffer(intrinsics_bytes, np.float64).reshape(3, 3)
    rows, cols = np.mgrid[0:height, 0:width]
    uv = pixel_centres(rows.ravel(), cols.ravel())
    directions = unproject(uv, np.ones(len(uv)), np.eye(4), k)  # camera at the origin, identity rotation
    directions /= np.linalg.norm(directions, axis=-1, keepdims=True)
    directions.setflags(write=False)
    return directions


def scaled_intrinsics(intrinsics: np.ndarray, width: int, target_px: int) -> np.ndarray:
    """The intrinsics of the same camera (same field of view) at ``target_px`` instead of ``width`` pixels."""
    scale = np.diag([target_px / width, target_px / width, 1.0])
    return scale @ np.asarray(intrinsics, np.float64)


class Coverage:
    """Which faces of a mesh the pixels of given cameras see (Embree ray casting)."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray):
        try:
            from embreex import mesh_construction, rtcore_scene
        except ImportError as error:  # a dependency of the project; say what is missing
            raise ImportError("coverage needs the Embree binding `embreex` (pip install embreex)") from error
        triangles = np.asarray(vertices, np.float64)[np.asarray(faces)]
        if len(triangles) == 0:
            raise ValueError("coverage: the mesh has no faces")
        self.area = 0.5 * np.linalg.norm(
            np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0]), axis=1
        )
        self.scene = rtcore_scene.EmbreeScene()
        mesh_construction.TriangleMesh(self.scene, triangles.astype(np.float32))
        self.num_faces = len(triangles)

    def visible_faces(self, c2w: np.ndarray, intrinsics: np.ndarray, height: int, width: int) -> np.ndarray:
        """(F,) bool: faces hit by a pixel ray of the camera ``c2w``."""
        origins, directions = camera_rays(c2w, intrinsics, height, width)
        hits = self.scene.run(np.ascontiguousarray(origins, np.float32), directions.astype(np.float32),
                              output=1)["primID"]  # fmt: skip
        seen = np.zeros(self.num_faces, dtype=bool)
        seen[hits[hits >= 0]] = True
        return seen

    def scores(self, seen: np.ndarray) -> dict[str, float]:
        """Vis and Vis. A. of a (F,) visibility mask."""
        return {"vis": float(seen.mean()), "vis_a": float(self.area[seen].sum() / self.area.sum())}


class Reconstruction(Protocol):
    def render(self, c2w: np.ndarray, intrinsics: np.ndarray, height: int, width: int) -> np.ndarray:
        """(N, H, W, 3) float32 images on white at (N, 4, 4) poses."""
        ...

    def points(self) -> np.ndarray:
        """(P, 3) points on the reconstructed surface (for the mesh metrics)."""
        ...


class Backbone(Protocol):
    """Builds a reconstruction from views (``name`` is what tables show)."""

    name: str

    def fit(self, views: Views) -> Reconstruction: ...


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
        footprint: disc radius in source pixels (the labels' ``DepthSplatSynthesizer`` uses 0.85
            for one view; with many views the discs overlap anyway, and larger discs widen silhouettes).
        surface_thickness, max_radius_px: the splatting settings (``pun_lightning.geometry.splat``).
        min_alpha: coverage a pixel needs to become a point.
        edge_slope: the depth range of a 3×3 neighbourhood, in pixel footprints, that marks a depth edge.
        carve: clear rendered pixels outside the input views' visual hull (``FusedPointCloud``).
    """

    name = "fused-points"

    def __init__(self, footprint: float = 0.6, surface_thickness: float = 0.02, max_radius_px: int = 3,
                 min_alpha: float = 0.99, edge_slope: float = 8.0, carve: bool = True):  # fmt: skip
        self.footprint, self.surface_thickness, self.max_radius_px = footprint, surface_thickness, max_radius_px
        self.min_alpha, self.edge_slope, self.carve = min_alpha, edge_slope, carve

    def view_points(self, rgba: np.ndarray, depth: np.ndarray, c2w: np.ndarray, k: np.ndarray):
        """Points of one view: ``(xyz, rgba, pixel size)`` of the reliable pixels and of the edge pixels."""
        window = depth_neighbourhood(depth)
        with np.errstate(invalid="ignore"):
            flat = (window.max(axis=0) - window.min(axis=0)) < self.edge_slope * depth / k[0, 0]
        reliable = (rgba[..., 3] >= self.min_alpha) & np.isfinite(depth) & flat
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
        return FusedPointCloud(xyz, rgba, pixel * self.footprint, edge_xyz, edge_rgba, edge_pixel * self.footprint,
                               source, edge_source, views if self.carve else None, self.surface_thickness,
                               self.max_radius_px)  # fmt: skip


BACKBONES = ("fused-points", "radiance-field", "nerfstudio")


def make_backbone(name: str, settings: dict | None = None, object_scale: float | None = None) -> Backbone:
    """A backbone by name (``backbone`` key of evaluate / select): ``fused-points`` (``FusedPoints``
    keyword arguments in ``settings``), ``radiance-field`` (``RadianceFieldConfig`` fields; the scene
    box follows ``object_scale`` unless ``settings`` names its own) or ``nerfstudio`` (an external
    nerfstudio, ``NerfstudioConfig`` fields)."""
    from pun_lightning.avs.radiance_field import RadianceFieldBackbone, RadianceFieldConfig

    settings = dict(settings or {})
    if name == "fused-points":
        return FusedPoints(**settings)
    if name == "radiance-field":
        if object_scale is not None:
            settings.setdefault("object_scale", object_scale)
        known = {field.name for field in dataclasses.fields(RadianceFieldConfig)}
        unknown = sorted(set(settings) - known)
        if unknown:
            raise ValueError(f"radiance_field: unknown key(s) {unknown}; the keys are {sorted(known)}")
        return RadianceFieldBackbone(RadianceFieldConfig(**settings))
    if name == "nerfstudio":
        from pun_lightning.avs.nerfstudio import NerfstudioBackbone, nerfstudio_config

        return NerfstudioBackbone(nerfstudio_config(settings))
    raise ValueError(f"backbone: {name!r} is not one of {list(BACKBONES)}")


class Scorer:
    """Scores view sets of one object (its evaluation views, mesh and surface samples are prepared once).

    Args:
        eval_views: ground truth at the evaluation poses.
        vertices, faces: the object's mesh in the world (centred, at its ``objects.scale``).
        backbone: the reconstruction backbone (default ``FusedPoints``).
        metrics: image metrics (default PSNR, SSIM, MSE; LPIPS with weights).
        surface_samples: true-surface points for the mesh metrics.
        cr_threshold: the completion-ratio distance as a fraction of the mesh's bounding-box diagonal
            (0.01: 0.02 world units for the default object scale 2), so CR does not change with the
            object's size; Acc and Comp are in world units, as in the paper.
        coverage_px: rays per image side for coverage (the views' field of view, any image size); None:
            the views' own resolution. Vis counts faces some ray hits, so it must be sampled finely
            enough that small faces are not missed between rays: at 64 px a pixel spans 0.023 world
            units at the object's centre, and with unit-diagonal objects Vis of 20 views read 0.72 on
            a procedural rifle whose value at 512 px (the reference's evaluation resolution, the
            default) is 0.89 (0.88 at 256 px).
    """

    def __init__(self, eval_views: Views, vertices: np.ndarray, faces: np.ndarray, backbone: Backbone | None = None,
                 metrics: ImageMetrics | None = None, surface_samples: int = 10_000, cr_threshold: float = 0.01,
                 seed: int = 0, coverage_px: int | None = 512):  # fmt: skip
        self.eval_views = eval_views
        self.backbone = backbone or FusedPoints()
        self.metrics = metrics or ImageMetrics()
        self.coverage = Coverage(vertices, faces)
        self.surface = sample_surface(vertices, faces, surface_samples, seed)
        self.cr_threshold, self.seed, self.coverage_px = cr_threshold, seed, coverage_px
        vertices = np.asarray(vertices, np.float64)
        self.cr_distance = cr_threshold * float(np.linalg.norm(vertices.max(axis=0) - vertices.min(axis=0)))
        self.truth = torch.from_numpy(eval_views.on_white)
        # The 40 evaluation poses repeat (each pole 5 times, equal to rounding): render each pose once.
        rounded = np.round(eval_views.c2w.reshape(len(eval_views), -1), 6)  # a micron at the camera
        _, first, self._pose_of_view = np.unique(rounded, axis=0, return_index=True, return_inverse=True)
        self._distinct_c2w = eval_views.c2w[first]
        self.stopwatch = Stopwatch("fit", "score")  # seconds fitting the backbone and scoring its renders
        self._seen: dict[bytes, np.ndarray] = {}  # faces seen per pose: methods and seeds share bank views

    def visible_faces(self, c2w: np.ndarray, intrinsics: np.ndarray, width: int) -> np.ndarray:
        """(F,) faces seen from one pose at the coverage resolution (cached per pose)."""
        key = np.asarray(c2w, np.float64).tobytes() + np.asarray(intrinsics, np.float64).tobytes()
        if key not in self._seen:
            px = self.coverage_px or width
            self._seen[key] = self.coverage.visible_faces(c2w, scaled_intrinsics(intrinsics, width, px), px, px)
        return self._seen[key]

    def score(self, views: Views, prefixes: list[int] | None = None) -> dict[int, dict[str, float]]:
        """Scores of the first ``k`` views for every ``k`` in ``prefixes`` (default: all of them)."""
        prefixes = sorted({min(k, len(views)) for k in (prefixes or [len(views)])})
        height, width = views.rgba.shape[1:3]
        if height != width:
            raise ValueError(f"scoring expects square views, got {height}×{width}")
        seen = np.zeros(self.coverage.num_faces, dtype=bool)
        seen_by = []
        for index in range(len(views)):
            seen |= self.visible_faces(views.c2w[index], views.intrinsics, width)
            seen_by.append(seen.copy())
        results = {}
        for k in prefixes:
            with self.stopwatch("fit"):
                # A backbone scored by an external tool (nerfstudio's ns-eval) needs the evaluation views.
                extra = {"eval_views": self.eval_views} if getattr(self.backbone, "needs_eval_views", False) else {}
                reconstruction = self.backbone.fit(views[np.arange(k)], **extra)
            with self.stopwatch("score"):
                results[k] = self._score(reconstruction, seen_by[k - 1])
        return results

    def _score(self, reconstruction: Reconstruction, seen: np.ndarray) -> dict[str, float]:
        """Image metrics at the evaluation views, mesh metrics, and coverage of the faces ``seen``.

        A reconstruction with ``image_scores()`` (an external run that scored itself) gives its own
        image metrics and no mesh metrics."""
        if hasattr(reconstruction, "image_scores"):
            return {**reconstruction.image_scores(), **self.coverage.scores(seen)}
        eval_height, eval_width = self.eval_views.rgba.shape[1:3]
        distinct = reconstruction.render(self._distinct_c2w, self.eval_views.intrinsics, eval_height, eval_width)
        images = distinct[self._pose_of_view.reshape(-1)]
        per_view = self.metrics(torch.from_numpy(images), self.truth)
        values = {name: float(value.mean()) for name, value in per_view.items()}
        # The reference's PSNR: of the MSE pooled over the evaluation views (``psnr`` is the mean of per-view PSNR).
        values["psnr_pooled"] = float(-10 * torch.log10(per_view["mse"].double().mean().clamp_min(1e-10)))
        values.update(surface_metrics(reconstruction.points(), self.surface, self.cr_distance))
        values.update(self.coverage.scores(seen))
        return values
