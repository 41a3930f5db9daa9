"""The reference code's baselines, as its code runs them, and the uniform lattice told its budget.

The PUN repository (ZhangLab-DeepNeuroCogLab/PUN, HEAD fbd106b; ``shared/reference/PROTOCOL.md`` §7,
docs/PROTOCOL.md) has no runner for "uniform". Its sphere-uniform and random baselines are these,
each observed at **radius 2** (``radius_m`` of their registry entries; the candidates, the input views
and the 40 evaluation views are at 2.732):

============================  ==================================================================
``random-ref``                20 draws of ``Discrete(48)``, the canonical HEALPix nside-2 directions,
                              **with replacement** (``fep_nbv/scripts/RL_policy_eval/random_policy.py``
                              L33-51): about 16.5 distinct views of 20
``tammes-ref``                greedy farthest-point selection of 20 of the 48 canonical HEALPix
                              directions from index 0 (+Z) (``tammes_policy.py`` L26-49, L68-102)
``tammes-ref-continuous``     20 random unit vectors (``np.random.seed(42)``, whatever the run's seed),
                              500 steps of Coulomb repulsion (Σ diff / d³, step 0.01, renormalised);
                              the reference's ``* 2`` is the radius (``tammes_policy_continuous.py``
                              L18-36, L72-82)
``fibonacci-ref``             ``generate_fibonacci_viewpoints`` (``fep_nbv/utils/generate_viewpoints.py``
                              L181-198): points at i + 0.5, φ = 2π(i + 0.5)/golden ratio,
                              θ = arccos(1 − 2(i + 0.5)/N), rotated (``rotate_to_target``, L23-53) so
                              that point 0 is at +Z; not rotated onto the shared first view
============================  ==================================================================

Each is a plan (``PlannedSelector.plan``): the whole set at once, observed in one batch, from the
run's seed where it draws. The sequential ones (``random-ref``: its draws in order; ``tammes-ref``:
the greedy order) are scored by prefix, like every method; the two whose set depends on its size
(``fibonacci-ref``, ``tammes-ref-continuous``) are ``budgeted`` methods: planned again for each number
of views scored, as the reference would run them with that budget.

``uniform-budget`` is this project's ``uniform`` told the budget: a Fibonacci lattice of exactly ``k``
views rotated onto the shared first view, for each ``k`` scored (``uniform`` scores the prefixes of its
``num_views`` plan). ``uniform-rotation`` is the lattice under a random rotation drawn from the seed:
seeds 0-7 are 8 uniform-like sets, whose best and mean bound what any selection can gain at this
scale (studies/verdict/README.md).
"""

from __future__ import annotations

import abc

import numpy as np

from pun_lightning.avs.selectors import Choice, SelectorBase
from pun_lightning.geometry import canonical_anchors, fibonacci_sphere, minimal_rotation, normalize, random_rotation

#: The reference's camera distance for its RL-environment baselines (``shapenet_RL_env.py`` L82, L109).
REFERENCE_RADIUS_M = 2.0
#: The reference's action space: the canonical HEALPix directions at nside 2.
REFERENCE_NSIDE = 2
_GOLDEN_RATIO = (1.0 + np.sqrt(5.0)) / 2.0


def reference_random(count: int, rng: np.random.Generator) -> np.ndarray:
    """(count,) indices of ``count`` draws with replacement from the 48 canonical HEALPix directions."""
    return rng.integers(0, 12 * REFERENCE_NSIDE**2, size=count)


def tammes_discrete(directions: np.ndarray, count: int) -> list[int]:
    """The reference's ``find_tammes_subset``: indices of ``count`` of the (N, 3) unit ``directions``,
    greedily, each next one maximising the least angle to those chosen, starting from index 0 (ties:
    the lowest index, as ``np.argmax``)."""
    angles = np.arccos(np.clip(directions @ directions.T, -1.0, 1.0))
    chosen = [0]
    for _ in range(1, count):
        chosen.append(int(np.argmax(np.min(angles[chosen], axis=0))))
    return chosen


def tammes_continuous(count: int, seed: int = 42, steps: int = 500, lr: float = 0.01) -> np.ndarray:
    """The reference's continuous Tammes set: ``count`` Gaussian unit vectors from ``np.random.seed(seed)``,
    ``steps`` steps of Coulomb repulsion (each point moves by ``lr`` · Σ_j (pᵢ − pⱼ)/‖pᵢ − pⱼ‖³, then
    back onto the sphere)."""
    points = normalize(np.random.RandomState(seed).randn(count, 3))
    for _ in range(steps):
        difference = points[:, None] - points[None]  # (N, N, 3): pᵢ − pⱼ
        distance = np.linalg.norm(difference, axis=-1)
        np.fill_diagonal(distance, np.inf)
        points = normalize(points + lr * (difference / distance[..., None] ** 3).sum(axis=1))
    return points


def fibonacci_reference(count: int) -> np.ndarray:
    """The reference's ``generate_fibonacci_viewpoints`` directions: point 0 rotated onto +Z."""
    index = np.arange(count, dtype=np.float64) + 0.5
    phi = 2.0 * np.pi * index / _GOLDEN_RATIO
    theta = np.arccos(1.0 - 2.0 * index / count)
    points = np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], axis=-1)
    rotated = points @ minimal_rotation(points[0], np.array([0.0, 0.0, 1.0])).T
    rotated[0] = (0.0, 0.0, 1.0)  # exact, rather than within rounding
    return rotated


class PlannedSelector(SelectorBase):
    """A selector that plans its whole set at once (``plan``); the rollout observes it in one batch."""

    @abc.abstractmethod
    def plan(self, num_views: int, rng: np.random.Generator) -> np.ndarray:
        """(num_views, 3) unit directions, in the order they are taken."""

    def choose(self, candidates: np.ndarray) -> Choice:
        raise RuntimeError(f"{self.name} plans its views at once; the rollout uses plan()")


class ReferenceRandomSelector(PlannedSelector):
    def plan(self, num_views: int, rng: np.random.Generator) -> np.ndarray:
        return canonical_anchors(REFERENCE_NSIDE)[reference_random(num_views, rng)]


class TammesSelector(PlannedSelector):
    def plan(self, num_views: int, rng: np.random.Generator) -> np.ndarray:
        anchors = canonical_anchors(REFERENCE_NSIDE)
        if num_views > len(anchors):
            raise ValueError(f"{self.name} chooses among the {len(anchors)} HEALPix directions, not {num_views}")
        return anchors[tammes_discrete(anchors, num_views)]


class TammesContinuousSelector(PlannedSelector):
    def plan(self, num_views: int, rng: np.random.Generator) -> np.ndarray:
        return tammes_continuous(num_views)  # the reference's fixed seed 42, not the run's


class FibonacciReferenceSelector(PlannedSelector):
    def plan(self, num_views: int, rng: np.random.Generator) -> np.ndarray:
        return fibonacci_reference(num_views)


class UniformRotationSelector(PlannedSelector):
    """A Fibonacci lattice of ``num_views`` points under a random rotation drawn from the seed."""

    def plan(self, num_views: int, rng: np.random.Generator) -> np.ndarray:
        return fibonacci_sphere(num_views) @ random_rotation(rng).T
