"""Pinhole cameras on a sphere around the object: poses, intrinsics and projection.

Conventions (PROTOCOL §1), defined here once for the whole project:

- World: right-handed, Z up, object centred on the origin with bounding-box diagonal
  ``DEFAULT_OBJECT_SCALE`` = 2 (the reference's framing: a unit-diagonal object scaled ×2, the NMR
  setting of Splatter-Image; ``objects.scale`` changes it).
- Pose: a 4×4 camera-to-world matrix ``c2w`` in the OpenGL/Blender convention: the camera looks
  down its own −Z axis, +X is image right, +Y is image up. Columns 0–2 are the camera axes in world
  coordinates, column 3 the camera centre. This is the ``transform_matrix`` of NeRF/nerfstudio
  ``transforms.json``.
- Look-at: the camera looks at the origin with its +Y as close as possible to world +Z (Blender's
  ``to_track_quat('-Z', 'Y')``). At the poles, where that is undefined, the pose is the limit of the
  regular pose as the camera approaches the pole along the meridian φ = 90° (the +Y half-plane): camera
  +X = world −X at both poles, camera +Y = world −Y at the north pole and world +Y at the south pole.
  This reproduces the reference's evaluation poses.
- Pixels: image coordinates ``(u, v)`` in pixels with the origin at the top-left corner of the image,
  ``u`` to the right, ``v`` down; pixel ``(i, j)`` (row, column) covers ``[j, j+1) × [i, i+1)`` so its
  centre is ``(j + 0.5, i + 0.5)``. The principal point of a centred camera is ``(W/2, H/2)``.
- Depth: distance along the camera's −Z axis (Blender's Z pass), not along the ray.
"""

from __future__ import annotations

import functools
import math
import sys
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # torch loads where a tensor is made (the functions below), not here
    import torch

from pun_lightning.geometry.sphere import normalize

#: Camera distance from the object centre, in Blender units (PROTOCOL §1).
DEFAULT_RADIUS_M = 2.732
#: Bounding-box diagonal of an object in the world, in Blender units (PROTOCOL §1: unit diagonal, ×2).
DEFAULT_OBJECT_SCALE = 2.0
#: Full field of view of the square images, in degrees.
DEFAULT_FOV_DEG = 30.0

# A camera whose direction is within this sine of the Z axis uses the pole fallback.
_POLE_SINE_EPS = 1e-9


def look_at(camera_positions: np.ndarray) -> np.ndarray:
    """Camera-to-world poses of cameras looking at the origin, Z up.

    Args:
        camera_positions: (..., 3) camera centres in world coordinates (non-zero).

    Returns:
        (..., 4, 4) ``c2w`` matrices (see the module docstring for the convention and pole fallback).
    """
    positions = np.asarray(camera_positions, dtype=np.float64)
    backward = normalize(positions, name="camera_positions")  # camera +Z, pointing away from the target
    world_up = np.array([0.0, 0.0, 1.0])
    right = np.cross(world_up, backward)
    right_norm = np.linalg.norm(right, axis=-1, keepdims=True)
    at_pole = right_norm[..., 0] < _POLE_SINE_EPS
    right = np.where(at_pole[..., None], np.array([-1.0, 0.0, 0.0]), right / np.maximum(right_norm, 1e-300))
    up = np.cross(backward, right)

    pose = np.zeros((*positions.shape[:-1], 4, 4))
    pose[..., :3, 0] = right
    pose[..., :3, 1] = up
    pose[..., :3, 2] = backward
    pose[..., :3, 3] = positions
    pose[..., 3, 3] = 1.0
    return pose


def look_at_directions(directions: np.ndarray, radius_m: float = DEFAULT_RADIUS_M) -> np.ndarray:
    """(..., 3) view directions → (..., 4, 4) look-at poses at distance ``radius_m``."""
    return look_at(normalize(directions, name="directions") * radius_m)


def focal_length_px(fov_deg: float, size_px: int) -> float:
    """Focal length in pixels for a full field of view across ``size_px`` pixels."""
    if not 0.0 < fov_deg < 180.0:
        raise ValueError(f"fov_deg must be in (0, 180), got {fov_deg!r}")
    if size_px <= 0:
        raise ValueError(f"image size must be a positive number of pixels, got {size_px!r}")
    return 0.5 * size_px / np.tan(0.5 * np.radians(fov_deg))


def intrinsics(fov_deg: float = DEFAULT_FOV_DEG, width_px: int = 64, height_px: int | None = None) -> np.ndarray:
    """(3, 3) pinhole intrinsics ``K`` for a horizontal field of view and a resolution.

    Square pixels, principal point at the image centre ``(W/2, H/2)``. For 512 px and 30°,
    ``fx = 955.405``.
    """
    height_px = width_px if height_px is None else height_px
    focal = focal_length_px(fov_deg, width_px)
    if height_px <= 0:
        raise ValueError(f"image size must be a positive number of pixels, got {height_px!r}")
    return np.array([[focal, 0.0, 0.5 * width_px], [0.0, focal, 0.5 * height_px], [0.0, 0.0, 1.0]])


def world_to_camera(c2w: np.ndarray) -> np.ndarray:
    """(..., 4, 4) camera-to-world poses → (..., 4, 4) world-to-camera matrices (rigid inverse)."""
    c2w = np.asarray(c2w, dtype=np.float64)
    rotation_t = np.swapaxes(c2w[..., :3, :3], -1, -2)
    w2c = np.zeros_like(c2w)
    w2c[..., :3, :3] = rotation_t
    w2c[..., :3, 3] = -np.einsum("...ij,...j->...i", rotation_t, c2w[..., :3, 3])
    w2c[..., 3, 3] = 1.0
    return w2c


def pixel_centres(rows, cols):
    """Row and column indices → (..., 2) pixel-centre coordinates ``(u, v) = (col + 0.5, row + 0.5)``
    (the module's pixel convention); numpy arrays or torch tensors."""
    torch = sys.modules.get("torch")  # not loaded: rows cannot be a tensor
    if torch is not None and isinstance(rows, torch.Tensor):
        return torch.stack([cols + 0.5, rows + 0.5], dim=-1)
    return np.stack([np.asarray(cols) + 0.5, np.asarray(rows) + 0.5], axis=-1)


def project(points_world: np.ndarray, c2w: np.ndarray, intrinsics_px: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Project world points into a camera.

    Args:
        points_world: (..., N, 3) points.
        c2w: (..., 4, 4) camera-to-world pose.
        intrinsics_px: (3, 3) or (..., 3, 3) ``K``.

    Returns:
        ``(uv_px, depth)``: (..., N, 2) pixel coordinates (module convention: origin top-left, v down)
        and (..., N) depth along the camera's −Z (positive in front of the camera).
    """
    w2c = world_to_camera(c2w)
    points = np.asarray(points_world, dtype=np.float64)
    camera = np.einsum("...ij,...nj->...ni", w2c[..., :3, :3], points) + w2c[..., None, :3, 3]
    depth = -camera[..., 2]
    k = np.asarray(intrinsics_px, dtype=np.float64)
    safe_depth = np.where(np.abs(depth) < 1e-12, 1e-12, depth)
    u = k[..., None, 0, 2] + k[..., None, 0, 0] * camera[..., 0] / safe_depth
    v = k[..., None, 1, 2] - k[..., None, 1, 1] * camera[..., 1] / safe_depth
    return np.stack([u, v], axis=-1), depth


def unproject(uv_px: np.ndarray, depth: np.ndarray, c2w: np.ndarray, intrinsics_px: np.ndarray) -> np.ndarray:
    """Inverse of ``project``: (..., N, 2) pixels with (..., N) depth → (..., N, 3) world points."""
    uv = np.asarray(uv_px, dtype=np.float64)
    depth = np.asarray(depth, dtype=np.float64)
    k = np.asarray(intrinsics_px, dtype=np.float64)
    x = (uv[..., 0] - k[..., None, 0, 2]) / k[..., None, 0, 0] * depth
    y = -(uv[..., 1] - k[..., None, 1, 2]) / k[..., None, 1, 1] * depth
    camera = np.stack([x, y, -depth], axis=-1)
    c2w = np.asarray(c2w, dtype=np.float64)
    return np.einsum("...ij,...nj->...ni", c2w[..., :3, :3], camera) + c2w[..., None, :3, 3]


def project_torch(
    points: torch.Tensor, c2w: torch.Tensor, intrinsics_px: torch.Tensor, min_depth: float = 1e-6
) -> tuple[torch.Tensor, torch.Tensor]:
    """``project`` for torch tensors (CPU or GPU), one point set into many cameras.

    Args:
        points: (P, 3) world points.
        c2w: (T, 4, 4) camera-to-world poses.
        intrinsics_px: (3, 3) ``K`` shared by the cameras.
        min_depth: points with a smaller depth are behind (or on) the camera plane; their pixel
            coordinates are computed at depth 1 and mean nothing (mask them with ``depth > min_depth``).

    Returns:
        ``(uv_px, depth)``: (T, P, 2) pixel coordinates and (T, P) depth along each camera's −Z.
    """
    import torch  # deferred (see angular_distance_torch)

    rotation_t = c2w[:, :3, :3].transpose(1, 2)  # world → camera: R^T (x − c)
    camera = (
        torch.einsum("tij,pj->tpi", rotation_t, points) - torch.einsum("tij,tj->ti", rotation_t, c2w[:, :3, 3])[:, None]
    )
    depth = -camera[..., 2]
    safe_depth = torch.where(depth > min_depth, depth, torch.ones_like(depth))
    u = intrinsics_px[0, 2] + intrinsics_px[0, 0] * camera[..., 0] / safe_depth
    v = intrinsics_px[1, 2] - intrinsics_px[1, 1] * camera[..., 1] / safe_depth
    return torch.stack([u, v], dim=-1), depth


def unproject_torch(
    uv_px: torch.Tensor, depth: torch.Tensor, c2w: torch.Tensor, intrinsics_px: torch.Tensor
) -> torch.Tensor:
    """``unproject`` for torch tensors, one pose per pixel: (M, 2) pixels, (M,) depths, (M, 4, 4) poses,
    (3, 3) ``K`` → (M, 3) world points."""
    import torch  # deferred (see angular_distance_torch)

    x = (uv_px[:, 0] - intrinsics_px[0, 2]) / intrinsics_px[0, 0] * depth
    y = -(uv_px[:, 1] - intrinsics_px[1, 2]) / intrinsics_px[1, 1] * depth
    camera = torch.stack([x, y, -depth], dim=-1)
    return torch.einsum("mij,mj->mi", c2w[:, :3, :3], camera) + c2w[:, :3, 3]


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


def camera_rays_torch(c2w: torch.Tensor, intrinsics: torch.Tensor, height: int, width: int,
                      rows: torch.Tensor | None = None, cols: torch.Tensor | None = None):  # fmt: skip
    """Origins, unit directions and the cosine to the optical axis of rays through pixel centres.

    ``c2w`` (N, 4, 4); all pixels of every view (N·H·W rays, view-major) or, with ``rows`` / ``cols``
    (M,) and ``c2w`` (M, 4, 4), one ray per entry. Returns (M, 3), (M, 3), (M,).
    """
    import torch  # deferred (see angular_distance_torch)

    if rows is None:
        grid_rows, grid_cols = torch.meshgrid(torch.arange(height, device=c2w.device),
                                              torch.arange(width, device=c2w.device), indexing="ij")  # fmt: skip
        rows = grid_rows.reshape(1, -1).expand(len(c2w), -1).reshape(-1)
        cols = grid_cols.reshape(1, -1).expand(len(c2w), -1).reshape(-1)
        c2w = c2w.repeat_interleave(height * width, dim=0)
    uv = pixel_centres(rows.to(c2w.dtype), cols.to(c2w.dtype))
    # The point at depth 1 along each pixel's ray (the projection convention's own inverse): its offset
    # from the camera is the ray, and 1 / its length the cosine to the optical axis.
    offset = unproject_torch(uv, torch.ones_like(uv[:, 0]), c2w, intrinsics) - c2w[:, :3, 3]
    length = offset.norm(dim=-1)
    return c2w[:, :3, 3], offset / length[:, None], 1.0 / length


#: The fields of view a pinhole camera may have (``check_intrinsics``).
MIN_FOV_DEG, MAX_FOV_DEG = 0.1, 170.0


def check_intrinsics(k: np.ndarray, width_px: int, height_px: int, where: str = "camera") -> None:
    """Refuse a pinhole camera no image can come from: a size that is not positive, a focal length that
    is not a positive finite number (0 puts every ray at infinity; a negative one turns the image 180°),
    or a principal point outside the image (``ValueError`` naming ``where``, the value and the bound)."""
    k = np.asarray(k, np.float64)
    if not (int(width_px) > 0 and int(height_px) > 0):
        raise ValueError(f"{where}: image size {width_px}×{height_px} px; expected positive w and h")
    if k.shape != (3, 3) or not np.isfinite(k).all():
        raise ValueError(f"{where}: intrinsics {k.tolist()} are not a 3×3 matrix of finite numbers")
    for name, value, size in (("fl_x", k[0, 0], width_px), ("fl_y", k[1, 1], height_px)):
        if not value > 0:
            raise ValueError(f"{where}: {name} = {value:g} px; a focal length is positive")
        fov = math.degrees(2 * math.atan(0.5 * size / value))
        if not MIN_FOV_DEG <= fov <= MAX_FOV_DEG:  # 1e-9 px or 1e12 px: no camera; a fisheye is no pinhole
            raise ValueError(f"{where}: {name} = {value:g} px gives a {fov:.3g}° field of view over {size} px; a "
                             f"pinhole camera here has {MIN_FOV_DEG:g}°..{MAX_FOV_DEG:g}°")  # fmt: skip
    if k[0, 1] != 0 or not np.array_equal(k[2], [0.0, 0.0, 1.0]) or k[1, 0] != 0:
        raise ValueError(f"{where}: intrinsics {k.tolist()} are skewed or not a pinhole matrix (expected "
                         "[[fx, 0, cx], [0, fy, cy], [0, 0, 1]])")  # fmt: skip
    for name, value, size in (("cx", k[0, 2], width_px), ("cy", k[1, 2], height_px)):
        if not 0.0 <= value <= size:
            raise ValueError(f"{where}: {name} = {value:g} px is outside the image (0..{size} px)")
