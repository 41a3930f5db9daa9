"""A user's world frame and the model's: where a capture rig's poses meet the training convention.

The model's frame is the one every render of this project uses: the object at the origin, Z up,
cameras ``DEFAULT_RADIUS_M`` from it, looking at it (``look_at``). A user's frame is anything
rigid: the object's centre anywhere, cameras at some radius, any orientation. ``WorldFrame`` maps
between them with one similarity,

    p_model = scale · R (p_user − centre),   scale = model_radius_m / radius_m,

applied to camera centres; camera orientations are rotated by ``R`` (their own axes keep the
OpenGL / nerfstudio convention: +X right, +Y up, looking along −Z). ``R`` is given, or made from the
user's up axis (``WorldFrame.from_up``), which fixes the frame up to a turn about that axis.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from pun_lightning.geometry.cameras import DEFAULT_RADIUS_M, look_at
from pun_lightning.geometry.sphere import minimal_rotation

#: Default tolerance of ``check_poses``: a camera must look within this angle of the centre.
LOOK_AT_TOLERANCE_DEG = 5.0
#: Default tolerance of ``check_poses`` on the camera distance, as a fraction of ``radius_m``: the model
#: saw every training view from one distance, so a capture much nearer or farther sees another object
#: size (a camera at 2 % of the radius sits inside the object).
DISTANCE_TOLERANCE = 0.25


class PoseError(ValueError):
    """A camera pose that cannot be used (not finite, not rigid, or not looking at the centre)."""


@dataclasses.dataclass(frozen=True)
class WorldFrame:
    """A user's frame (see the module docstring).

    Attributes:
        centre: (3,) the object's centre in the user's frame.
        radius_m: the cameras' distance from the centre in the user's units.
        rotation: (3, 3) the rotation ``R`` from the user's axes to the model's.
        model_radius_m: the camera distance the model was trained at.
    """

    centre: np.ndarray
    radius_m: float
    rotation: np.ndarray
    model_radius_m: float = DEFAULT_RADIUS_M

    def __post_init__(self) -> None:
        centre = np.asarray(self.centre, np.float64).reshape(3)
        rotation = np.asarray(self.rotation, np.float64).reshape(3, 3)
        if not np.isfinite(centre).all():
            raise ValueError(f"centre: {centre.tolist()} is not finite")
        if not (np.isfinite(self.radius_m) and self.radius_m > 0):
            raise ValueError(f"radius: {self.radius_m!r}; expected a positive camera distance")
        if not (np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-6) and np.linalg.det(rotation) > 0):
            raise ValueError(f"rotation: {rotation.tolist()} is not a rotation")
        object.__setattr__(self, "centre", centre)
        object.__setattr__(self, "rotation", rotation)

    @classmethod
    def from_up(cls, centre, radius_m: float, up=(0.0, 0.0, 1.0), model_radius_m: float = DEFAULT_RADIUS_M):
        """The frame whose ``up`` axis becomes the model's +Z (the least rotation that does it)."""
        up = np.asarray(up, np.float64)
        if up.shape != (3,) or not np.isfinite(up).all() or np.linalg.norm(up) == 0:
            raise ValueError(f"up: {np.asarray(up).tolist()}; expected a non-zero 3-vector")
        return cls(centre, radius_m, minimal_rotation(up / np.linalg.norm(up), np.array([0.0, 0.0, 1.0])),
                   model_radius_m)  # fmt: skip

    @property
    def scale(self) -> float:
        return self.model_radius_m / self.radius_m

    def to_model(self, c2w: np.ndarray) -> np.ndarray:
        """(..., 4, 4) user-frame poses → model-frame poses."""
        c2w = np.asarray(c2w, np.float64)
        out = np.array(c2w, copy=True)
        out[..., :3, :3] = self.rotation @ c2w[..., :3, :3]
        out[..., :3, 3] = self.scale * (c2w[..., :3, 3] - self.centre) @ self.rotation.T
        return out

    def from_model(self, c2w: np.ndarray) -> np.ndarray:
        """(..., 4, 4) model-frame poses → user-frame poses (the inverse of ``to_model``)."""
        c2w = np.asarray(c2w, np.float64)
        out = np.array(c2w, copy=True)
        out[..., :3, :3] = self.rotation.T @ c2w[..., :3, :3]
        out[..., :3, 3] = c2w[..., :3, 3] @ self.rotation / self.scale + self.centre
        return out

    def check_poses(self, c2w: np.ndarray, tolerance_deg: float = LOOK_AT_TOLERANCE_DEG, names=None,
                    distance_tolerance: float = DISTANCE_TOLERANCE) -> None:  # fmt: skip
        """Raise ``PoseError`` naming the pose (``names[i]``, else its index) that is not finite, not a
        rigid transform, at the centre, farther than ``distance_tolerance · radius_m`` from the radius,
        or looking more than ``tolerance_deg`` away from the centre."""
        c2w = np.asarray(c2w, np.float64).reshape(-1, 4, 4)
        for index, pose in enumerate(c2w):
            name = names[index] if names is not None else f"pose {index}"
            if not np.isfinite(pose).all():
                raise PoseError(f"{name}: the pose has non-finite values")
            rotation = pose[:3, :3]
            if not (np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-4) and np.linalg.det(rotation) > 0
                    and np.allclose(pose[3], [0, 0, 0, 1], atol=1e-6)):  # fmt: skip
                raise PoseError(f"{name}: not a rigid camera-to-world transform (its rotation part is not a "
                                "rotation, or its last row is not 0 0 0 1)")  # fmt: skip
            to_centre = self.centre - pose[:3, 3]
            distance = float(np.linalg.norm(to_centre))
            if distance < 1e-9 * self.radius_m:
                raise PoseError(f"{name}: the camera is at the centre {self.centre.tolist()}")
            if abs(distance / self.radius_m - 1.0) > distance_tolerance:
                raise PoseError(f"{name}: the camera is {distance:.4g} from the centre, {distance / self.radius_m:.0%} "
                                f"of the radius {self.radius_m:.4g} (tolerance ±{distance_tolerance:.0%}); give "
                                "the cameras' distance as the radius, or leave out this capture")  # fmt: skip
            angle = np.degrees(np.arccos(np.clip(-rotation[:, 2] @ to_centre / distance, -1.0, 1.0)))
            if angle > tolerance_deg:
                raise PoseError(f"{name}: the camera looks {angle:.1f}° away from the centre "
                                f"{self.centre.tolist()} (tolerance {tolerance_deg}°)")  # fmt: skip


def roll_correction(c2w_model: np.ndarray) -> np.ndarray:
    """(3, 3) rotation from a model-frame camera's axes to those of the ``look_at`` camera at the same
    centre (the training convention): identity for a camera that is upright and looks at the origin."""
    c2w_model = np.asarray(c2w_model, np.float64)
    reference = look_at(c2w_model[:3, 3])[:3, :3]
    return reference.T @ c2w_model[:3, :3]
