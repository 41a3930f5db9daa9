"""The one home of viewpoint geometry: directions, HEALPix anchors, cameras, samplers, camera files,
and point splatting (``splatting``: the rasteriser of the NUM labels and the fused-point backbone).

Frames, units and conventions are documented in ``cameras`` (poses, pixels, depth) and ``sphere``
(spherical coordinates); every other module imports them from here.
"""

from pun_lightning.geometry.anchors import (
    DEFAULT_NSIDE,
    canonical_anchors,
    check_nside,
    healpix_directions,
    nside_for_num_anchors,
    num_anchors,
    view_anchors,
    view_rotations,
)
from pun_lightning.geometry.cameras import (
    DEFAULT_FOV_DEG,
    DEFAULT_OBJECT_SCALE,
    DEFAULT_RADIUS_M,
    camera_rays,
    camera_rays_torch,
    focal_length_px,
    intrinsics,
    look_at,
    look_at_directions,
    pixel_centres,
    project,
    project_torch,
    scaled_intrinsics,
    unproject,
    unproject_torch,
    world_to_camera,
)
from pun_lightning.geometry.samplers import (
    SAMPLERS,
    fibonacci_sphere,
    sample_area_uniform,
    sample_directions,
    sample_polar_uniform,
)
from pun_lightning.geometry.sphere import (
    angular_distance,
    angular_distance_torch,
    cartesian_to_spherical,
    minimal_rotation,
    normalize,
    spherical_to_cartesian,
)
from pun_lightning.geometry.splatting import depth_neighbourhood, fill_silhouette_depth, splat
from pun_lightning.geometry.transforms_json import (
    CameraSet,
    eval_c2w,
    load_eval_poses,
    read_transforms,
    write_transforms,
)

__all__ = [
    "DEFAULT_FOV_DEG",
    "DEFAULT_NSIDE",
    "DEFAULT_OBJECT_SCALE",
    "DEFAULT_RADIUS_M",
    "SAMPLERS",
    "CameraSet",
    "angular_distance",
    "angular_distance_torch",
    "camera_rays",
    "camera_rays_torch",
    "canonical_anchors",
    "cartesian_to_spherical",
    "check_nside",
    "depth_neighbourhood",
    "eval_c2w",
    "fibonacci_sphere",
    "fill_silhouette_depth",
    "focal_length_px",
    "healpix_directions",
    "intrinsics",
    "load_eval_poses",
    "look_at",
    "look_at_directions",
    "minimal_rotation",
    "normalize",
    "nside_for_num_anchors",
    "num_anchors",
    "pixel_centres",
    "project",
    "project_torch",
    "read_transforms",
    "sample_area_uniform",
    "sample_directions",
    "sample_polar_uniform",
    "scaled_intrinsics",
    "spherical_to_cartesian",
    "splat",
    "unproject",
    "unproject_torch",
    "view_anchors",
    "view_rotations",
    "world_to_camera",
    "write_transforms",
]
