"""Scoring a set of views (PROTOCOL §5): coverage, a reconstruction's images, and its surface.

- **Coverage** (``Coverage``; depends only on the views): every pixel of every selected view casts a
  ray at the object's mesh (Embree, through ``embreex``); ``vis`` is the fraction of mesh faces hit
  by at least one ray, ``vis_a`` the same weighted by face area. Faces no camera outside the object
  can see (interiors of intersecting parts) count as unseen, as in the paper.
- **Reconstruction** (``Backbone`` protocol: ``fit(views) -> Reconstruction`` with ``render`` and
  ``points``). The default, ``FusedPoints`` (``pun_lightning.avs.fused_points``), fuses the views' RGB-D
  into one coloured point set (one point per covered pixel, the un-projection of the NUM labels'
  synthesis) and renders it with the same z-buffered disc splatting. ``RadianceFieldBackbone``
  (``pun_lightning.avs.radiance_field``) trains a voxel radiance field from scratch on the views'
  colour and alpha only. ``NerfstudioBackbone`` (``pun_lightning.avs.nerfstudio``) runs an external
  nerfstudio (``ns-train``, then ``ns-eval``, whose scores it reads back);
  ``pun_lightning.avs.backbones`` registers them by name (``make_backbone``).
- **Image metrics** at the 40 evaluation views against their renders: PSNR, SSIM, MSE (and LPIPS
  with local weights), per view, then averaged (``pun_lightning.metrics.ImageMetrics``); and
  ``psnr_pooled``, the reference's PSNR: of the MSE averaged over the 40 views; ``psnr_distinct``, the
  mean per-view PSNR over the 32 distinct evaluation poses (in the 40 frames each pole is 5 of them,
  so the poles weigh 25 % in ``psnr``, 6 % here).
- **The new instrument's image scores** (``masked``, ``holdout``): ``psnr_masked``, the per-view PSNR
  over the union of the true and rendered silhouettes (``pun_lightning.metrics.masked_psnr``: the
  whole frame is mostly white background); ``psnr_holdout`` and ``psnr_holdout_masked``, the same two
  PSNRs at a second grid, ``holdout`` (``pun_lightning.geometry.holdout_c2w``: a lattice under the
  object's own random rotation, no pose repeated, never a candidate), which no method can align with.
- **Mesh metrics** (iMAP / NICE-SLAM): ``acc`` = mean distance from reconstruction points to points
  sampled on the true surface, ``comp`` = mean distance the other way, ``cr`` = fraction of true
  surface points within ``cr_threshold`` times the mesh's bounding-box diagonal (0.01: 0.02 world
  units at the default object scale 2) of the reconstruction. Acc and comp are in world units.
  Lower is better for acc and comp; higher for everything else (``HIGHER_IS_BETTER``).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
import torch

from pun_lightning.avs.fused_points import FusedPoints
from pun_lightning.geometry import camera_rays, scaled_intrinsics
from pun_lightning.metrics import HIGHER_IS_CERTAIN, ImageMetrics, masked_psnr
from pun_lightning.timing import Stopwatch
from pun_lightning.views import Views

#: Direction of every score (True: higher is better); image metrics take theirs from ``pun_lightning.metrics``.
HIGHER_IS_BETTER = {
    **HIGHER_IS_CERTAIN,
    "psnr_pooled": True,
    "psnr_distinct": True,
    "psnr_masked": True,
    "psnr_holdout": True,
    "psnr_holdout_masked": True,
    "lpips_alex": False,
    "acc": False,
    "comp": False,
    "cr": True,
    "vis": True,
    "vis_a": True,
}
#: Column order of the paper's table, each reference convention beside this project's: ``psnr`` (mean of
#: per-view PSNR) then ``psnr_pooled`` (the reference's), ``lpips`` (VGG) then ``lpips_alex`` (the reference's).
TABLE_COLUMNS = (
    "psnr",
    "psnr_pooled",
    "psnr_distinct",
    "psnr_masked",
    "psnr_holdout",
    "psnr_holdout_masked",
    "ssim",
    "lpips",
    "lpips_alex",
    "mse",
    "acc",
    "comp",
    "cr",
    "vis",
    "vis_a",
)
#: What each column is, for the notes under the tables.
COLUMN_NOTES = {
    "psnr": "mean over the 40 views of per-view PSNR",
    "psnr_pooled": "PSNR of the MSE pooled over the 40 views (the reference's)",
    "psnr_distinct": "mean per-view PSNR over the 32 distinct evaluation poses (each pole once)",
    "psnr_masked": "mean per-view PSNR over the union of the true and rendered silhouettes (metrics.masked_psnr)",
    "psnr_holdout": "mean per-view PSNR at the held-out grid (the object's own rotated lattice, holdout_views)",
    "psnr_holdout_masked": "psnr_masked at the held-out grid",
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
    """Builds a reconstruction from views (``pun_lightning.avs.backbones`` registers them by ``name``).

    Declared hooks, which ``Scorer`` reads:

    - ``needs_eval_views``: ``fit(views, eval_views=...)`` also takes the evaluation views (an external
      tool that scores its own run, nerfstudio's ns-eval);
    - ``scores_itself``: its reconstructions give ``image_scores()`` instead of ``render`` (no mesh
      metrics then).
    """

    name: str
    needs_eval_views: bool
    scores_itself: bool

    def fit(self, views: Views, **inputs) -> Reconstruction: ...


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
        holdout: ground truth at a second evaluation grid (``psnr_holdout``; module docstring). None: none.
        masked: also score the masked PSNRs (``psnr_masked``, and ``psnr_holdout_masked`` with ``holdout``).
    """

    def __init__(self, eval_views: Views, vertices: np.ndarray, faces: np.ndarray, backbone: Backbone | None = None,
                 metrics: ImageMetrics | None = None, surface_samples: int = 10_000, cr_threshold: float = 0.01,
                 seed: int = 0, coverage_px: int | None = 512, holdout: Views | None = None,
                 masked: bool = False):  # fmt: skip
        self.eval_views = eval_views
        self.holdout, self.masked = holdout, masked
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
        self._distinct_c2w, self._first_of_pose = eval_views.c2w[first], first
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
                extra = {"eval_views": self.eval_views} if self.backbone.needs_eval_views else {}
                reconstruction = self.backbone.fit(views[np.arange(k)], **extra)
            with self.stopwatch("score"):
                results[k] = self._score(reconstruction, seen_by[k - 1])
        return results

    def _score(self, reconstruction: Reconstruction, seen: np.ndarray) -> dict[str, float]:
        """Image metrics at the evaluation views, mesh metrics, and coverage of the faces ``seen``.

        A backbone that ``scores_itself`` (an external run) gives its reconstruction's own image metrics
        and no mesh metrics."""
        if self.backbone.scores_itself:
            return {**reconstruction.image_scores(), **self.coverage.scores(seen)}
        eval_height, eval_width = self.eval_views.rgba.shape[1:3]
        distinct = reconstruction.render(self._distinct_c2w, self.eval_views.intrinsics, eval_height, eval_width)
        images = distinct[self._pose_of_view.reshape(-1)]
        per_view = self.metrics(torch.from_numpy(images), self.truth)
        values = {name: float(value.mean()) for name, value in per_view.items()}
        # The reference's PSNR: of the MSE pooled over the evaluation views (``psnr`` is the mean of per-view PSNR).
        values["psnr_pooled"] = float(-10 * torch.log10(per_view["mse"].double().mean().clamp_min(1e-10)))
        # PSNR over the distinct poses (32 of the 40: each pole is 5 frames, 25 % of the plain mean).
        values["psnr_distinct"] = float(per_view["psnr"][torch.as_tensor(self._first_of_pose)].mean())
        if self.masked:
            alpha = torch.from_numpy(self.eval_views.rgba[..., 3])
            values["psnr_masked"] = _nanmean(masked_psnr(torch.from_numpy(images), self.truth, alpha))
        if self.holdout is not None:
            height, width = self.holdout.rgba.shape[1:3]
            rendered = torch.from_numpy(reconstruction.render(self.holdout.c2w, self.holdout.intrinsics, height, width))
            truth = torch.from_numpy(self.holdout.on_white)
            values["psnr_holdout"] = float(self.metrics(rendered, truth)["psnr"].mean())
            if self.masked:
                alpha = torch.from_numpy(self.holdout.rgba[..., 3])
                values["psnr_holdout_masked"] = _nanmean(masked_psnr(rendered, truth, alpha))
        values.update(surface_metrics(reconstruction.points(), self.surface, self.cr_distance))
        values.update(self.coverage.scores(seen))
        return values


def _nanmean(values: torch.Tensor) -> float:
    """The mean of the finite values (a view whose silhouettes are both empty has no masked PSNR)."""
    finite = values[torch.isfinite(values)]
    return float(finite.mean()) if len(finite) else float("nan")
