"""Seeded samplers of view directions on the unit sphere (candidate views, uniform baselines).

Every sampler returns (N, 3) float64 unit vectors in the world frame (Z up). Randomised samplers take
``seed``: an int, or a ``numpy.random.Generator`` to draw from (the caller owns its state), so that
all selection methods in one run can be fed identical candidate sets.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from pun_lightning.geometry.sphere import spherical_to_cartesian

SamplerName = Literal["area_uniform", "polar_uniform"]
#: Names accepted by ``sample_directions`` (and by configs).
SAMPLERS: tuple[str, ...] = ("area_uniform", "polar_uniform")

_GOLDEN_ANGLE_RAD = np.pi * (3.0 - np.sqrt(5.0))


def _generator(seed: int | np.random.Generator) -> np.random.Generator:
    if isinstance(seed, np.random.Generator):
        return seed
    return np.random.default_rng(seed)


def _check_count(count: int) -> int:
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 0:
        raise ValueError(f"the number of directions must be a non-negative integer, got {count!r}")
    return int(count)


def sample_area_uniform(count: int, seed: int | np.random.Generator) -> np.ndarray:
    """Directions uniform over the sphere's area (cos θ and φ uniform). About 13.4% lie within 30° of a pole."""
    rng = _generator(seed)
    count = _check_count(count)
    cos_theta = rng.uniform(-1.0, 1.0, size=count)
    phi = rng.uniform(0.0, 2.0 * np.pi, size=count)
    return spherical_to_cartesian(np.arccos(cos_theta), phi)


def sample_polar_uniform(count: int, seed: int | np.random.Generator) -> np.ndarray:
    """The reference implementation's sampler: θ and φ uniform, so samples crowd the poles.

    About a third (60°/180°) lie within 30° of a pole. Kept as an option to reproduce the reference.
    """
    rng = _generator(seed)
    count = _check_count(count)
    theta = rng.uniform(0.0, np.pi, size=count)
    phi = rng.uniform(0.0, 2.0 * np.pi, size=count)
    return spherical_to_cartesian(theta, phi)


def sample_directions(name: SamplerName, count: int, seed: int | np.random.Generator) -> np.ndarray:
    """Dispatch to a sampler by its config name (one of ``SAMPLERS``)."""
    if name == "area_uniform":
        return sample_area_uniform(count, seed)
    if name == "polar_uniform":
        return sample_polar_uniform(count, seed)
    raise ValueError(f"unknown sampler {name!r}; expected one of {', '.join(SAMPLERS)}")


def cap_lattice(count: int, full: int) -> np.ndarray:
    """(count, 3) ``count`` near-evenly spaced directions on the cap around +Z that holds
    ``min(1, count / full)`` of the sphere's area: ``fibonacci_sphere``'s spiral with its bands squeezed
    into the cap (point ``i`` at ``z = 1 − f (2i + 1)/count``, f the fraction); the whole sphere's
    ``fibonacci_sphere(count)`` from ``full`` points on."""
    count = _check_count(count)
    if full < 1:
        raise ValueError(f"full must be a positive number of views, got {full}")
    if count >= full:
        return fibonacci_sphere(count)
    index = np.arange(count, dtype=np.float64)
    z = 1.0 - (count / full) * (2.0 * index + 1.0) / count
    phi = np.mod(index * _GOLDEN_ANGLE_RAD, 2.0 * np.pi)
    return spherical_to_cartesian(np.arccos(z), phi)


def fibonacci_sphere(count: int) -> np.ndarray:
    """``count`` near-evenly spaced directions (golden-angle spiral), deterministic.

    Point ``i`` has ``z = 1 − (2i + 1)/count`` (equal-area bands, none exactly at a pole) and
    azimuth ``i`` golden angles.
    """
    count = _check_count(count)
    index = np.arange(count, dtype=np.float64)
    z = 1.0 - (2.0 * index + 1.0) / max(count, 1)
    phi = np.mod(index * _GOLDEN_ANGLE_RAD, 2.0 * np.pi)
    return spherical_to_cartesian(np.arccos(z), phi)
