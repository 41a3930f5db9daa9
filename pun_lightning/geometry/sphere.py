"""Directions on the sphere: coordinates, angular distances and minimal rotations.

Frame: right-handed world, Z up (Blender's). Angles are in radians unless the name says ``_deg``.
Spherical coordinates: θ (``theta_rad``) is the polar angle from +Z in [0, π]; φ (``phi_rad``) is
``atan2(y, x)`` in [0, 2π).

Every function is vectorised over leading batch dimensions and works in float64.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # torch loads where a tensor is made (the functions below), not here
    import torch

_ZERO_LENGTH_EPS = 1e-12
# Directions closer than this (in radians) to opposite are treated as exactly opposite: below it the
# rotation axis from their cross product is less accurate (~1e-16 / angle) than the half-turn fallback.
_ANTIPODE_SINE_EPS = 1e-8


def normalize(directions: np.ndarray, name: str = "direction") -> np.ndarray:
    """Unit vectors along ``directions``.

    Args:
        directions: (..., 3) vectors of any non-zero length.
        name: what the vectors are, for the error message.

    Returns:
        (..., 3) float64 unit vectors.

    Raises:
        ValueError: if the last dimension is not 3, a vector is not finite or has zero length.
    """
    vectors = np.asarray(directions, dtype=np.float64)
    if vectors.ndim == 0 or vectors.shape[-1] != 3:
        raise ValueError(f"{name}: expected an array of shape (..., 3), got shape {vectors.shape}")
    if not np.all(np.isfinite(vectors)):
        bad = np.argwhere(~np.isfinite(vectors).all(axis=-1))[0]
        raise ValueError(f"{name}: vector at index {tuple(bad)} is not finite: {vectors[tuple(bad)]}")
    lengths = np.linalg.norm(vectors, axis=-1, keepdims=True)
    if np.any(lengths < _ZERO_LENGTH_EPS):
        bad = np.argwhere(lengths[..., 0] < _ZERO_LENGTH_EPS)[0]
        raise ValueError(
            f"{name}: vector at index {tuple(bad)} has zero length ({vectors[tuple(bad)]}); "
            "a direction needs a non-zero vector"
        )
    return vectors / lengths


def spherical_to_cartesian(
    theta_rad: np.ndarray | float, phi_rad: np.ndarray | float, radius: np.ndarray | float = 1.0
) -> np.ndarray:
    """Points from spherical coordinates.

    Args:
        theta_rad: (...) polar angle from +Z.
        phi_rad: (...) azimuth, ``atan2(y, x)``.
        radius: (...) distance from the origin.

    Returns:
        (..., 3) points ``r · (sinθ cosφ, sinθ sinφ, cosθ)``.
    """
    theta, phi, radius = np.broadcast_arrays(
        np.asarray(theta_rad, np.float64), np.asarray(phi_rad, np.float64), np.asarray(radius, np.float64)
    )
    sin_theta = np.sin(theta)
    return radius[..., None] * np.stack([sin_theta * np.cos(phi), sin_theta * np.sin(phi), np.cos(theta)], axis=-1)


def cartesian_to_spherical(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Spherical coordinates of points.

    Args:
        points: (..., 3) non-zero points.

    Returns:
        ``(radius, theta_rad, phi_rad)``, each (...); θ in [0, π], φ in [0, 2π).
    """
    points = np.asarray(points, dtype=np.float64)
    radius = np.linalg.norm(points, axis=-1)
    unit = normalize(points, name="points")
    theta = np.arccos(np.clip(unit[..., 2], -1.0, 1.0))
    phi = np.mod(np.arctan2(unit[..., 1], unit[..., 0]), 2.0 * np.pi)
    # mod can return 2π for tiny negative angles; fold them back into [0, 2π).
    phi = np.where(phi >= 2.0 * np.pi, 0.0, phi)
    return radius, theta, phi


def angular_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Pairwise angles between two sets of directions.

    Args:
        a: (..., N, 3) directions (any non-zero length).
        b: (..., M, 3) directions; leading dimensions broadcast against ``a``'s.

    Returns:
        (..., N, M) angles in radians, in [0, π].
    """
    unit_a = normalize(a, name="a")
    unit_b = normalize(b, name="b")
    cosine = np.einsum("...nc,...mc->...nm", unit_a, unit_b)
    return np.arccos(np.clip(cosine, -1.0, 1.0))


def angular_distance_torch(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """``angular_distance`` for torch tensors (CPU or GPU; for the selection policy).

    Args:
        a: (..., N, 3) directions (any non-zero length).
        b: (..., M, 3) directions.

    Returns:
        (..., N, M) angles in radians.
    """
    import torch  # deferred: the numpy functions here are imported by commands that never load torch

    unit_a = a / a.norm(dim=-1, keepdim=True)
    unit_b = b / b.norm(dim=-1, keepdim=True)
    return torch.arccos((unit_a @ unit_b.transpose(-1, -2)).clamp(-1.0, 1.0))


def minimal_rotation(source: np.ndarray, target: np.ndarray) -> np.ndarray:
    """The rotation of least angle that takes direction ``source`` to direction ``target``.

    Rodrigues' formula in axis-angle form, about the axis ``source × target`` by the angle
    ``atan2(|source × target|, source · target)``, which stays orthonormal to rounding even when the two
    are nearly opposite. When they are opposite (to within ``1e-8`` rad) the axis is undefined; the
    rotation is then the half-turn about the unit axis ``normalize(source × e)``, where ``e`` is the
    world axis (X, then Y, then Z on ties) least aligned with ``source``, followed by the (tiny) minimal
    rotation from ``−source`` to ``target``. For ``source = +Z`` and ``target = −Z`` this is the
    half-turn about ``+Z × X = +Y``, i.e. ``diag(−1, 1, −1)``.

    Args:
        source: (..., 3) directions.
        target: (..., 3) directions; leading dimensions broadcast.

    Returns:
        (..., 3, 3) proper rotation matrices ``R`` with ``R @ source_unit == target_unit``.
    """
    u = normalize(source, name="source")
    v = normalize(target, name="target")
    u, v = np.broadcast_arrays(u, v)
    opposite = (np.linalg.norm(np.cross(u, v), axis=-1) < _ANTIPODE_SINE_EPS) & (np.einsum("...c,...c->...", u, v) < 0)
    if not np.any(opposite):
        return _axis_angle_rotation(u, v)

    half_turn_axis = _perpendicular(u)
    half_turn = 2.0 * half_turn_axis[..., :, None] * half_turn_axis[..., None, :] - np.eye(3)
    flipped = np.where(opposite[..., None], -u, u)
    rotation = _axis_angle_rotation(flipped, v)
    return np.where(opposite[..., None, None], rotation @ half_turn, rotation)


def _axis_angle_rotation(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(..., 3) unit vectors, not opposite → (..., 3, 3) minimal rotations taking ``u`` to ``v``."""
    cross = np.cross(u, v)
    sine = np.linalg.norm(cross, axis=-1)
    angle = np.arctan2(sine, np.einsum("...c,...c->...", u, v))
    # Where u ≈ v the axis is arbitrary and the angle ~0: any unit axis gives the identity.
    axis = np.where((sine > 0.0)[..., None], cross / np.maximum(sine, 1e-300)[..., None], np.array([0.0, 0.0, 1.0]))
    skew = _skew(axis)
    identity = np.broadcast_to(np.eye(3), (*u.shape[:-1], 3, 3))
    return identity + np.sin(angle)[..., None, None] * skew + (1.0 - np.cos(angle))[..., None, None] * (skew @ skew)


def _skew(vectors: np.ndarray) -> np.ndarray:
    """(..., 3) → (..., 3, 3) cross-product matrices ``[v]×``."""
    x, y, z = vectors[..., 0], vectors[..., 1], vectors[..., 2]
    zero = np.zeros_like(x)
    return np.stack(
        [
            np.stack([zero, -z, y], axis=-1),
            np.stack([z, zero, -x], axis=-1),
            np.stack([-y, x, zero], axis=-1),
        ],
        axis=-2,
    )


def _perpendicular(unit: np.ndarray) -> np.ndarray:
    """(..., 3) unit vectors → (..., 3) unit vectors perpendicular to them (deterministic choice)."""
    least_aligned = np.argmin(np.abs(unit), axis=-1)
    basis = np.eye(3)[least_aligned]
    perpendicular = np.cross(unit, basis)
    return perpendicular / np.linalg.norm(perpendicular, axis=-1, keepdims=True)


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """A (3, 3) rotation uniform over SO(3) (the QR of a Gaussian matrix, signs fixed)."""
    q, r = np.linalg.qr(rng.standard_normal((3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q
