"""A radiance field trained from scratch on the chosen views: explicit voxel grids in pure PyTorch.

The reconstruction backbone that can tell view sets apart (the fused points reproject the chosen
views with their true depth and saturate, studies/backbones/README.md). It is a DVGO / Plenoxels-style field with no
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
  added. The grid is kept only on the block of the lattice around the hull (``hull_block``).
- **Training.** Adam on a batch of rays a step, photometric MSE plus an opacity term against the
  views' alpha and a total-variation term on the grid, both on the voxels that the hull's samples
  reach (``ActiveSet``); coarse-to-fine (``coarse_resolution`` for the
  first ``coarse_fraction`` of the steps, then the grid is upsampled to ``resolution``).
- **Warm start.** ``fit(views, init=previous)`` continues ``previous`` (its grid and step count) for
  ``iterations_per_view`` steps per added view: the paper's incremental protocol, used by the
  retraining baselines (``pun_lightning.avs.retraining``).
- **Outputs.** ``render`` gives RGB on white (the ``Reconstruction`` protocol); ``render_maps`` also
  opacity, expected depth along −Z and, on request, each ray's weight entropy (WD) and rendered
  variance (ActiveNeRF); ``render_rays`` also the packed samples themselves, and ``transmittance``
  the light that reaches a point from a camera (NVF's visibility); ``points()`` un-projects the
  expected depth of the chosen views' covered pixels, for Acc / Comp / CR.

The scene box is the cube of half-side ``box_margin · object_scale / 2`` around the origin: objects
are centred with bounding-box diagonal ``object_scale`` (``pun_lightning.geometry.DEFAULT_OBJECT_SCALE``),
so every object fits it whatever its proportions.

The modules, by role:

- ``field_config``: ``RadianceFieldConfig`` (every setting), ``FIELD_REVISION`` and ``RadianceFieldError``;
- ``sampling``: the grid's lookups (``trilinear``, ``take_rows``) and packed-sample sums;
- ``hull``: the visual hull (``carve_hull``) and the block of the lattice around it (``hull_block``);
- ``field``: ``RadianceField``, its ray marching and maps, the voxels training touches (``ActiveSet``)
  and the WD / ActiveNeRF terms;
- ``backbone``: ``RadianceFieldBackbone``, the training loop and its coarse-to-fine schedule.
"""

from __future__ import annotations

from pun_lightning.avs.radiance_field.backbone import RadianceFieldBackbone, training_pixels, with_spans
from pun_lightning.avs.radiance_field.field import (
    BETA_MIN,
    ActiveSet,
    RadianceField,
    active_voxels,
    activenerf_loss,
    beta_squared,
    ray_entropy,
)
from pun_lightning.avs.radiance_field.field_config import (
    FIELD_REVISION,
    RadianceFieldConfig,
    RadianceFieldError,
    recorded,
)
from pun_lightning.avs.radiance_field.hull import (
    BLOCK_MARGIN,
    carve_hull,
    hull_block,
    hull_bounds,
    reblock,
    voxel_centres,
)
from pun_lightning.avs.radiance_field.sampling import (
    Trilinear,
    channels_table,
    corners,
    exclusive_segment_cumsum,
    prefix_lengths,
    take_rows,
    trilinear,
)

__all__ = [
    "BETA_MIN",
    "BLOCK_MARGIN",
    "FIELD_REVISION",
    "ActiveSet",
    "RadianceField",
    "RadianceFieldBackbone",
    "RadianceFieldConfig",
    "RadianceFieldError",
    "Trilinear",
    "active_voxels",
    "activenerf_loss",
    "beta_squared",
    "carve_hull",
    "channels_table",
    "corners",
    "exclusive_segment_cumsum",
    "hull_block",
    "hull_bounds",
    "prefix_lengths",
    "ray_entropy",
    "reblock",
    "recorded",
    "take_rows",
    "training_pixels",
    "trilinear",
    "voxel_centres",
    "with_spans",
]
