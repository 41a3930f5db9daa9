"""Candidate samplers: seeding, pole density (worked out analytically) and Fibonacci spacing."""

import numpy as np
import pytest

from pun_lightning.geometry import (
    SAMPLERS,
    angular_distance,
    fibonacci_sphere,
    sample_area_uniform,
    sample_directions,
    sample_polar_uniform,
)


def _fraction_near_poles(directions, within_deg=30.0):
    return float(np.mean(np.abs(directions[:, 2]) > np.cos(np.radians(within_deg))))


def test_area_uniform_pole_fraction():
    # Area of two 30° caps over the sphere: 1 − cos 30° = 0.1340.
    assert _fraction_near_poles(sample_area_uniform(200_000, seed=0)) == pytest.approx(1 - np.cos(np.pi / 6), abs=0.004)


def test_polar_uniform_pole_fraction():
    # θ uniform on [0°, 180°]: 60° of it lies within 30° of a pole, one third.
    assert _fraction_near_poles(sample_polar_uniform(200_000, seed=0)) == pytest.approx(1 / 3, abs=0.005)


@pytest.mark.parametrize("name", SAMPLERS)
def test_samplers_are_seeded_unit_vectors(name):
    first = sample_directions(name, 512, seed=3)
    assert first.shape == (512, 3)
    np.testing.assert_allclose(np.linalg.norm(first, axis=1), 1.0)
    np.testing.assert_array_equal(first, sample_directions(name, 512, seed=3))
    assert not np.allclose(first, sample_directions(name, 512, seed=4))
    # A shared generator advances: two draws differ.
    rng = np.random.default_rng(0)
    assert not np.allclose(sample_directions(name, 8, rng), sample_directions(name, 8, rng))


def test_area_uniform_has_no_preferred_direction():
    directions = sample_area_uniform(100_000, seed=1)
    np.testing.assert_allclose(directions.mean(axis=0), 0.0, atol=0.01)


def test_fibonacci_sphere_is_even():
    directions = fibonacci_sphere(1024)
    assert directions.shape == (1024, 3)
    np.testing.assert_allclose(np.linalg.norm(directions, axis=1), 1.0)
    np.testing.assert_allclose(directions.mean(axis=0), 0.0, atol=1e-3)
    angles = angular_distance(directions, directions)
    np.fill_diagonal(angles, np.inf)
    nearest_deg = np.degrees(angles.min(axis=1))
    # Each point covers 4π/N sr; for a hexagonal packing the spacing is ~sqrt(8π/(√3 N)) rad ≈ 6.8°.
    assert nearest_deg.min() > 5.0
    assert nearest_deg.max() < 8.0
    np.testing.assert_array_equal(directions, fibonacci_sphere(1024))


def test_bad_sampler_input_is_rejected():
    with pytest.raises(ValueError, match="unknown sampler 'gaussian'"):
        sample_directions("gaussian", 4, seed=0)
    with pytest.raises(ValueError, match="non-negative integer"):
        sample_area_uniform(-1, seed=0)


def test_cap_lattice_covers_a_cap_that_grows_with_the_budget():
    from pun_lightning.geometry import cap_lattice

    np.testing.assert_array_equal(cap_lattice(20, 20), fibonacci_sphere(20))  # the whole sphere from `full` on
    np.testing.assert_array_equal(cap_lattice(30, 20), fibonacci_sphere(30))
    for count in (5, 10):
        points = cap_lattice(count, 20)
        np.testing.assert_allclose(np.linalg.norm(points, axis=1), 1.0)
        fraction = count / 20  # the cap holds this share of the area: z from 1 down to 1 - 2f
        assert points[:, 2].min() >= 1 - 2 * fraction - 1e-12
        nearest = np.degrees(np.arccos(np.clip(np.sort(points @ points.T, axis=1)[:, -2], -1, 1)))
        spread = np.degrees(np.arccos(np.clip(np.sort(fibonacci_sphere(count) @ fibonacci_sphere(count).T,
                                                      axis=1)[:, -2], -1, 1)))  # fmt: skip
        assert nearest.mean() < 0.75 * spread.mean()  # closer together than the whole sphere's lattice
    with pytest.raises(ValueError, match="full must be a positive"):
        cap_lattice(5, 0)
