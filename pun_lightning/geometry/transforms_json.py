"""Camera sets in the NeRF / nerfstudio ``transforms.json`` format.

One file holds shared pinhole intrinsics (``fl_x``, ``fl_y``, ``cx``, ``cy``, ``w``, ``h``; or the
original NeRF's ``camera_angle_x``) and a list of ``frames``, each with a ``file_path`` and a 4×4
``transform_matrix``, the camera-to-world pose in this project's (and NeRF's) OpenGL convention
(``pun_lightning.geometry.cameras``). Frame order is kept.
"""

from __future__ import annotations

import dataclasses
import importlib.resources
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from pun_lightning.geometry.cameras import check_intrinsics, focal_length_px


@dataclasses.dataclass(frozen=True)
class CameraSet:
    """Cameras sharing one set of intrinsics.

    Attributes:
        c2w: (N, 4, 4) camera-to-world poses.
        width_px, height_px: image size.
        fl_x, fl_y: focal lengths in pixels.
        cx, cy: principal point in pixels (origin at the top-left corner).
        file_paths: N image paths, relative to the file's folder.
    """

    c2w: np.ndarray
    width_px: int
    height_px: int
    fl_x: float
    fl_y: float
    cx: float
    cy: float
    file_paths: tuple[str, ...]

    def __post_init__(self) -> None:
        c2w = np.asarray(self.c2w, dtype=np.float64)
        if c2w.ndim != 3 or c2w.shape[1:] != (4, 4):
            raise ValueError(f"c2w must have shape (N, 4, 4), got {c2w.shape}")
        if len(self.file_paths) != len(c2w):
            raise ValueError(f"{len(self.file_paths)} file paths for {len(c2w)} poses")
        object.__setattr__(self, "c2w", c2w)
        object.__setattr__(self, "file_paths", tuple(self.file_paths))
        check_intrinsics(self.intrinsics, self.width_px, self.height_px)

    def __len__(self) -> int:
        return len(self.c2w)

    @property
    def intrinsics(self) -> np.ndarray:
        """(3, 3) pinhole matrix ``K``."""
        return np.array([[self.fl_x, 0.0, self.cx], [0.0, self.fl_y, self.cy], [0.0, 0.0, 1.0]])

    @property
    def fov_x_deg(self) -> float:
        """Horizontal field of view in degrees."""
        return math.degrees(2.0 * math.atan(0.5 * self.width_px / self.fl_x))

    @property
    def fov_y_deg(self) -> float:
        """Vertical field of view in degrees."""
        return math.degrees(2.0 * math.atan(0.5 * self.height_px / self.fl_y))

    @property
    def positions(self) -> np.ndarray:
        """(N, 3) camera centres."""
        return self.c2w[:, :3, 3]

    @classmethod
    def from_fov(cls, c2w: np.ndarray, fov_deg: float, size_px: int, file_paths: list[str] | None = None) -> CameraSet:
        """Square images with a centred principal point and the given full field of view."""
        focal = focal_length_px(fov_deg, size_px)
        count = len(np.asarray(c2w))
        paths = file_paths if file_paths is not None else [f"images/{index:04d}.png" for index in range(count)]
        return cls(c2w, size_px, size_px, focal, focal, 0.5 * size_px, 0.5 * size_px, tuple(paths))


def _field(mapping: dict[str, Any], key: str, where: str, path: Path) -> Any:
    if key not in mapping:
        present = ", ".join(sorted(mapping)) or "none"
        raise KeyError(f"{path}: {where} has no field {key!r} (fields present: {present})")
    return mapping[key]


def _number(mapping: dict[str, Any], key: str, path: Path) -> float:
    """A top-level number of the file, finite, or ``ValueError`` naming the file, key and value."""
    value = mapping[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{path}: {key!r} = {value!r}; expected a finite number")
    return float(value)


def _pixels(mapping: dict[str, Any], key: str, path: Path) -> int:
    """An image side: a positive whole number of pixels (32.9 was truncated to 32)."""
    value = _field(mapping, key, "the top level", path)
    if (isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value)
            or value != int(value) or value < 1):  # fmt: skip
        raise ValueError(f"{path}: {key!r} = {value!r}; expected a positive whole number of pixels")
    return int(value)


def read_transforms(path: str | Path) -> CameraSet:
    """Read a ``transforms.json`` file.

    Intrinsics come from ``fl_x``/``fl_y`` (``fl_y`` defaults to ``fl_x``), or else from
    ``camera_angle_x``; ``w`` and ``h`` are required; ``cx``/``cy`` default to the image centre.

    Raises:
        FileNotFoundError: the file does not exist.
        ValueError: the file is not valid JSON, or a pose is not a 4×4 matrix of finite numbers.
        KeyError: a required field is missing; the message names the file, the frame and the field.
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as error:
        raise ValueError(f"{path}: not valid JSON ({error})") from error
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a JSON object at the top level, got {type(data).__name__}")

    width = _pixels(data, "w", path)
    height = _pixels(data, "h", path)
    if "fl_x" in data:
        fl_x = _number(data, "fl_x", path)
    elif "camera_angle_x" in data:
        angle = _number(data, "camera_angle_x", path)
        if not 0 < angle < math.pi:
            raise ValueError(f"{path}: 'camera_angle_x' = {angle!r} rad; a field of view is between 0 and π")
        fl_x = 0.5 * width / math.tan(0.5 * angle)
    else:
        raise KeyError(
            f"{path}: the top level has neither 'fl_x' nor 'camera_angle_x'; one is needed for the focal length"
        )
    fl_y = _number(data, "fl_y", path) if "fl_y" in data else fl_x
    cx = _number(data, "cx", path) if "cx" in data else 0.5 * width
    cy = _number(data, "cy", path) if "cy" in data else 0.5 * height

    frames = _field(data, "frames", "the top level", path)
    if not isinstance(frames, list):
        raise ValueError(f"{path}: 'frames' must be a list of frames, got {type(frames).__name__}")
    poses, file_paths = [], []
    for index, frame in enumerate(frames):
        where = f"frame {index}"
        if not isinstance(frame, dict):
            raise ValueError(f"{path}: {where} must be an object with file_path and transform_matrix")
        file_paths.append(str(_field(frame, "file_path", where, path)))
        value = _field(frame, "transform_matrix", where, path)
        try:
            matrix = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError):  # ragged rows, strings
            raise ValueError(f"{path}: {where} 'transform_matrix' must be a 4×4 matrix of finite numbers, got "
                             f"{str(value)[:60]!r}") from None  # fmt: skip
        if matrix.shape != (4, 4) or not np.all(np.isfinite(matrix)):
            raise ValueError(
                f"{path}: {where} 'transform_matrix' must be a 4×4 matrix of finite numbers, got shape {matrix.shape}"
            )
        poses.append(matrix)
    if not poses:
        raise ValueError(f"{path}: 'frames' is empty")
    try:
        return CameraSet(np.stack(poses), width, height, fl_x, fl_y, cx, cy, tuple(file_paths))
    except ValueError as error:
        raise ValueError(f"{path}: {error}") from None


def write_transforms(path: str | Path, cameras: CameraSet, extra: dict[str, Any] | None = None) -> Path:
    """Write ``cameras`` as a nerfstudio-compatible ``transforms.json`` (also readable by NeRF code).

    ``extra`` adds top-level fields (for example ``{"aabb_scale": 1}``). The file is written to a
    temporary name first and renamed, so a crash never leaves a truncated file.
    """
    path = Path(path)
    data: dict[str, Any] = {
        "camera_angle_x": 2.0 * math.atan(0.5 * cameras.width_px / cameras.fl_x),
        "camera_angle_y": 2.0 * math.atan(0.5 * cameras.height_px / cameras.fl_y),
        "fl_x": cameras.fl_x,
        "fl_y": cameras.fl_y,
        "cx": cameras.cx,
        "cy": cameras.cy,
        "w": cameras.width_px,
        "h": cameras.height_px,
        "camera_model": "OPENCV",
        "k1": 0.0,
        "k2": 0.0,
        "p1": 0.0,
        "p2": 0.0,
        **(extra or {}),
        "frames": [
            {"file_path": file_path, "transform_matrix": pose.tolist()}
            for file_path, pose in zip(cameras.file_paths, cameras.c2w, strict=True)
        ],
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(path.name + ".tmp")
    temporary.write_text(json.dumps(data, indent=2))
    temporary.replace(path)
    return path


def eval_c2w(radius_m: float) -> np.ndarray:
    """(40, 4, 4) the evaluation poses (``load_eval_poses``) moved to camera distance ``radius_m``."""
    c2w = load_eval_poses().c2w.copy()
    c2w[:, :3, 3] *= radius_m / np.linalg.norm(c2w[:, :3, 3], axis=-1, keepdims=True)
    return c2w


#: The held-out evaluation grid's draws: ``numpy.random.default_rng([HOLDOUT_STREAM, name_key(object)])``.
HOLDOUT_STREAM = 48_2026


def holdout_c2w(radius_m: float, count: int, name: str) -> np.ndarray:
    """(count, 4, 4) the held-out evaluation grid of object ``name``: a Fibonacci lattice of ``count``
    directions under a random rotation drawn from the object's name, at camera distance ``radius_m``.

    A second grid beside the reference's 40 poses (``eval_c2w``) that no method can align with: its
    rotation is the object's own, its poses do not repeat (the 40 repeat each pole five times), and no
    bank offers them as candidates (a bank's candidates are an unrotated lattice)."""
    from pun_lightning.geometry.cameras import look_at_directions
    from pun_lightning.geometry.samplers import fibonacci_sphere
    from pun_lightning.geometry.sphere import random_rotation
    from pun_lightning.seeding import name_key

    if count < 1:
        raise ValueError(f"the held-out grid needs at least one view, got {count}")
    rotation = random_rotation(np.random.default_rng([HOLDOUT_STREAM, name_key(name)]))
    return look_at_directions(fibonacci_sphere(count) @ rotation.T, radius_m)


def load_eval_poses() -> CameraSet:
    """The reference implementation's 40 evaluation cameras (512×512, 30° FOV, radius 2.732).

    Five meridians of eight poses each; each pole appears five times (32 unique positions).
    Shipped inside the package as ``pun_lightning/resources/eval_poses/transforms.json``.
    """
    resource = importlib.resources.files("pun_lightning").joinpath("resources/eval_poses/transforms.json")
    with importlib.resources.as_file(resource) as path:
        return read_transforms(path)
