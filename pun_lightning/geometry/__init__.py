"""The one home of viewpoint geometry: directions, HEALPix anchors, cameras, samplers, camera files,
and point splatting (``splatting``: the rasteriser of the NUM labels and the fused-point backbone).

Frames, units and conventions are documented in ``cameras`` (poses, pixels, depth) and ``sphere``
(spherical coordinates); every other module imports them from here.

The names below load on first use (PEP 562), each from its module, so that a command needing only
numpy's geometry (``python -m data_gen --help``, the configs) pays for neither torch nor healpy.
"""

from __future__ import annotations

import importlib
from typing import Any

#: public name → the module of this package that defines it
_HOMES = {
    "CameraSet": "transforms_json",
    "DEFAULT_FOV_DEG": "cameras",
    "DEFAULT_NSIDE": "anchors",
    "DEFAULT_OBJECT_SCALE": "cameras",
    "DEFAULT_RADIUS_M": "cameras",
    "SAMPLERS": "samplers",
    "angular_distance": "sphere",
    "angular_distance_torch": "sphere",
    "camera_rays": "cameras",
    "cap_lattice": "samplers",
    "camera_rays_torch": "cameras",
    "canonical_anchors": "anchors",
    "cartesian_to_spherical": "sphere",
    "check_intrinsics": "cameras",
    "check_nside": "anchors",
    "depth_neighbourhood": "splatting",
    "eval_c2w": "transforms_json",
    "holdout_c2w": "transforms_json",
    "fibonacci_sphere": "samplers",
    "fill_silhouette_depth": "splatting",
    "focal_length_px": "cameras",
    "healpix_directions": "anchors",
    "intrinsics": "cameras",
    "load_eval_poses": "transforms_json",
    "look_at": "cameras",
    "look_at_directions": "cameras",
    "minimal_rotation": "sphere",
    "normalize": "sphere",
    "nside_for_num_anchors": "anchors",
    "num_anchors": "anchors",
    "pixel_centres": "cameras",
    "project": "cameras",
    "random_rotation": "sphere",
    "project_torch": "cameras",
    "read_transforms": "transforms_json",
    "sample_area_uniform": "samplers",
    "sample_directions": "samplers",
    "sample_polar_uniform": "samplers",
    "scaled_intrinsics": "cameras",
    "spherical_to_cartesian": "sphere",
    "splat": "splatting",
    "unproject": "cameras",
    "unproject_torch": "cameras",
    "view_anchors": "anchors",
    "view_rotations": "anchors",
    "world_to_camera": "cameras",
    "write_transforms": "transforms_json",
}

__all__ = sorted(_HOMES)


def __getattr__(name: str) -> Any:
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{home}"), name)
    globals()[name] = value  # later lookups are plain attributes
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_HOMES))
