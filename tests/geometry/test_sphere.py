"""Spherical coordinates, angular distances and minimal rotations, against hand-worked answers."""

import numpy as np
import pytest

from pun_lightning.geometry import (
    angular_distance,
    cartesian_to_spherical,
    minimal_rotation,
    normalize,
    spherical_to_cartesian,
)


@pytest.mark.parametrize(
    ("theta_deg", "phi_deg", "expected"),
    [
        (0.0, 0.0, (0.0, 0.0, 1.0)),
        (180.0, 0.0, (0.0, 0.0, -1.0)),
        (90.0, 0.0, (1.0, 0.0, 0.0)),
        (90.0, 90.0, (0.0, 1.0, 0.0)),
        (90.0, 270.0, (0.0, -1.0, 0.0)),
        (60.0, 180.0, (-np.sqrt(3) / 2, 0.0, 0.5)),
    ],
)
def test_spherical_to_cartesian(theta_deg, phi_deg, expected):
    np.testing.assert_allclose(
        spherical_to_cartesian(np.radians(theta_deg), np.radians(phi_deg), 2.0), 2.0 * np.array(expected), atol=1e-12
    )


def test_cartesian_to_spherical_ranges_and_values():
    points = np.array([[0.0, -3.0, 0.0], [0.0, 0.0, -1.0], [1.0, 1.0, 0.0], [1.0, -1e-17, 0.0]])
    radius, theta, phi = cartesian_to_spherical(points)
    np.testing.assert_allclose(radius, [3.0, 1.0, np.sqrt(2), 1.0])
    np.testing.assert_allclose(np.degrees(theta), [90.0, 180.0, 90.0, 90.0])
    np.testing.assert_allclose(np.degrees(phi[:3]), [270.0, 0.0, 45.0])
    assert np.all((phi >= 0) & (phi < 2 * np.pi))


def test_spherical_round_trip():
    rng = np.random.default_rng(0)
    points = rng.normal(size=(1000, 3))
    radius, theta, phi = cartesian_to_spherical(points)
    np.testing.assert_allclose(spherical_to_cartesian(theta, phi, radius), points, atol=1e-12)


def test_angular_distance_hand_values_and_batching():
    a = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 2.0]])
    b = np.array([[0.0, 5.0, 0.0], [-1.0, 0.0, 0.0], [1.0, 0.0, 1.0]])
    expected = np.array([[90.0, 180.0, 45.0], [90.0, 90.0, 45.0]])
    np.testing.assert_allclose(np.degrees(angular_distance(a, b)), expected, atol=1e-9)
    batched = angular_distance(np.stack([a, a, a]), b)
    assert batched.shape == (3, 2, 3)


def test_minimal_rotation_hand_value():
    # X to Y: a quarter turn about +Z.
    expected = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    np.testing.assert_allclose(minimal_rotation(np.array([1.0, 0, 0]), np.array([0, 2.0, 0])), expected, atol=1e-15)


def test_minimal_rotation_is_minimal():
    rng = np.random.default_rng(1)
    source, target = normalize(rng.normal(size=(200, 3))), normalize(rng.normal(size=(200, 3)))
    rotation = minimal_rotation(source, target)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", rotation, source), target, atol=1e-12)
    # Rotation angle from the trace equals the angle between the directions, and the axis is fixed.
    angle = np.arccos(np.clip((np.trace(rotation, axis1=1, axis2=2) - 1) / 2, -1, 1))
    np.testing.assert_allclose(angle, np.arccos(np.sum(source * target, axis=1)), atol=1e-7)
    axis = normalize(np.cross(source, target))
    np.testing.assert_allclose(np.einsum("nij,nj->ni", rotation, axis), axis, atol=1e-12)


def test_minimal_rotation_of_opposite_directions_is_a_half_turn():
    source = normalize(np.array([[0.3, -0.2, 0.9], [1.0, 0, 0], [0, 0, 1.0]]))
    rotation = minimal_rotation(source, -source)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", rotation, source), -source, atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(rotation), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.trace(rotation, axis1=1, axis2=2), -1.0, atol=1e-12)  # angle π


def test_zero_and_non_finite_directions_are_rejected():
    with pytest.raises(ValueError, match=r"a: vector at index \(0, 1\) has zero length"):
        angular_distance(np.array([[[1.0, 0, 0], [0, 0, 0]]]), np.array([[1.0, 0, 0]]))
    with pytest.raises(ValueError, match="not finite"):
        normalize(np.array([np.nan, 0.0, 1.0]))
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 3\)"):
        normalize(np.zeros((4, 2)))


@pytest.mark.parametrize("offset_rad", [0.0, 1e-12, 1e-9, 1e-7, 1e-4, 1e-1])
def test_minimal_rotation_near_opposite_directions_stays_accurate(offset_rad):
    source = normalize(np.array([0.2, -0.5, 0.8]))
    side = normalize(np.cross(source, [1.0, 0.0, 0.0]))
    target = -source * np.cos(offset_rad) + side * np.sin(offset_rad)
    rotation = minimal_rotation(source, target)
    np.testing.assert_allclose(rotation @ source, target, atol=1e-8)
    np.testing.assert_allclose(rotation @ rotation.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(rotation) == pytest.approx(1.0)
