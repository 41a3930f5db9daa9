"""Where views come from: an environment returns the observation of an object at requested viewpoints.

Implementations of one protocol (``Environment``; defaults in ``EnvironmentBase``):

- ``BankEnvironment`` (here): a pre-rendered view bank (``pun_lightning.formats.banks``; made by
  ``python -m data_gen bank``). Candidates are drawn from the bank's dense directions and a request
  returns the nearest bank view, so a selection made from bank candidates is exact. Needs no bpy:
  this is what the training-time rollout callback uses.
- ``BlenderEnvironment`` (``pun_lightning.app.blender_environment``, where selection meets ``data_gen``):
  renders on demand at exactly the requested poses; candidates are fresh directions from a sampler
  (area-uniform by default). The default for evaluation of a mesh file.

Cameras always look at the origin from ``radius_m`` (``pun_lightning.geometry.look_at``).
"""

from __future__ import annotations

import abc
from pathlib import Path
from typing import Protocol

import numpy as np

from pun_lightning.formats.banks import ViewBank, load_bank, load_holdout, load_pool
from pun_lightning.geometry import normalize
from pun_lightning.geometry.samplers import SAMPLERS, SamplerName, sample_polar_uniform
from pun_lightning.timing import Stopwatch
from pun_lightning.views import Views


class Environment(Protocol):
    """One object to look at.

    Attributes:
        name: the object's name (``category/instance_id``).
        radius_m: camera distance.
        render_s: seconds spent producing observations so far (rendering or bank look-ups).
        object_scale: the object's bounding-box diagonal in the world (a bank's, as rendered; a mesh
            file's, as scaled), which sizes a radiance field's box; environments that score nothing
            (a capture session) need not have it.
        exact_poses: whether an observation is made at exactly the requested pose (rendered on demand)
            rather than at the nearest view held (a bank).
    """

    name: str
    radius_m: float
    render_s: float
    object_scale: float
    exact_poses: bool

    def observe(self, directions: np.ndarray) -> Views:
        """Observations at (N, 3) directions (the returned poses are the ones actually used)."""
        ...

    def observe_poses(self, c2w: np.ndarray) -> Views:
        """Observations at (N, 4, 4) logged poses (``rollout.replay``): the same views a selection got."""
        ...

    def observe_at(self, directions: np.ndarray, radius_m: float) -> Views:
        """Observations at (N, 3) directions from camera distance ``radius_m`` (a method's own radius,
        ``MethodEnvironment``); an environment that cannot raises ``ValueError`` naming what is missing."""
        ...

    def candidates_with(self, sampler: SamplerName, count: int, rng: np.random.Generator) -> np.ndarray:
        """(count, 3) candidates drawn with another sampler than the environment's (a method's own)."""
        ...

    def max_views(self) -> int:
        """The most views one selection may ask for (a bank: its distinct views)."""
        ...

    def candidates(self, count: int, rng: np.random.Generator) -> np.ndarray:
        """(count, 3) candidate directions drawn with ``rng``."""
        ...

    def eval_views(self) -> Views:
        """The 40 evaluation views (ground truth for image metrics)."""
        ...

    def holdout_views(self, count: int) -> Views:
        """The held-out evaluation grid of ``count`` views (``geometry.holdout_c2w``), rendered like the
        evaluation views; an environment that has none raises ``ValueError`` naming what makes it."""
        ...

    def mesh(self) -> tuple[np.ndarray, np.ndarray]:
        """The normalised mesh: (V, 3) vertices, (F, 3) faces (for coverage and mesh metrics)."""
        ...

    def describe(self) -> dict:
        """What a selection log records to rebuild this environment."""
        ...

    def close(self) -> None:
        """Release what the environment holds (a renderer); a no-op by default."""
        ...


class EnvironmentBase(abc.ABC):
    """Defaults of the ``Environment`` protocol: replay by direction, nothing to close; ``stopwatch``
    adds up the ``render`` seconds (``render_s``)."""

    exact_poses = False

    def __init__(self, name: str, radius_m: float):
        self.name, self.radius_m = name, radius_m
        self.stopwatch = Stopwatch("render")

    @property
    def render_s(self) -> float:
        return self.stopwatch["render"]

    @abc.abstractmethod
    def observe(self, directions: np.ndarray) -> Views:
        """Observations at (N, 3) directions (see ``Environment``)."""

    def observe_poses(self, c2w: np.ndarray) -> Views:
        """The observations at the directions and distances of (N, 4, 4) poses (every pose looks at the
        origin); poses at another distance than ``radius_m`` are observed there (``observe_at``)."""
        centres = np.asarray(c2w, np.float64).reshape(-1, 4, 4)[:, :3, 3]
        distance = np.linalg.norm(centres, axis=-1)
        directions = centres / distance[:, None]
        radii = np.round(distance, 3)
        if np.allclose(distance, self.radius_m, atol=1e-3):
            return self.observe(directions)
        parts = {}
        for radius in np.unique(radii):
            rows = np.flatnonzero(radii == radius)
            parts[radius] = (rows, self.observe_at(directions[rows], float(radius)))
        order = np.argsort(np.concatenate([rows for rows, _ in parts.values()]), kind="stable")
        return Views.concatenate([views for _, views in parts.values()])[order]

    def observe_at(self, directions: np.ndarray, radius_m: float) -> Views:
        """Observations from camera distance ``radius_m`` (see ``Environment``): here only ``radius_m``."""
        if abs(radius_m - self.radius_m) < 1e-3:
            return self.observe(directions)
        raise ValueError(f"{self.name}: this environment observes only at radius {self.radius_m}, not {radius_m}")

    @abc.abstractmethod
    def max_views(self) -> int:
        """The most views one selection may ask for (see ``Environment``)."""

    def close(self) -> None:
        return None


class MethodEnvironment:
    """``env`` as one method sees it: observed from its own camera distance (``radius_m``: the
    reference's baselines observe at 2, ``pun_lightning.avs.plans``) and with its own candidate
    sampler (``sampler``: ``pun-polar`` draws the reference's polar-uniform candidates), either None
    for the environment's. The evaluation views, the mesh and everything else are those of ``env``."""

    def __init__(self, env: Environment, radius_m: float | None = None, sampler: SamplerName | None = None):
        self.env, self._radius, self._sampler = env, radius_m, sampler
        self.radius_m = env.radius_m if radius_m is None else float(radius_m)

    def __getattr__(self, name: str):
        return getattr(self.env, name)

    def observe(self, directions: np.ndarray) -> Views:
        return self.env.observe(directions) if self._radius is None else self.env.observe_at(directions, self._radius)

    def candidates(self, count: int, rng: np.random.Generator) -> np.ndarray:
        if self._sampler is None:
            return self.env.candidates(count, rng)
        return self.env.candidates_with(self._sampler, count, rng)

    def describe(self) -> dict:
        extra = {"observe_radius_m": self._radius} if self._radius is not None else {}
        return {**self.env.describe(), **extra, **({"sampler": self._sampler} if self._sampler else {})}


def draw_from_pool(pool: np.ndarray, count: int, rng: np.random.Generator) -> np.ndarray:
    """``count`` distinct directions of a (P, 3) pool, uniformly at random (a bank's area-uniform candidates)."""
    return pool[rng.choice(len(pool), size=count, replace=False)]


class BankEnvironment(EnvironmentBase):
    """An environment backed by a view bank (no rendering).

    Args:
        bank: the bank or its folder.
        sampler: how candidates are drawn among the bank's views: ``area_uniform`` (a uniform subset of
            the bank's near-evenly spread views) or ``polar_uniform`` (the reference's sampler: each
            candidate is the bank view nearest to a direction uniform in θ and φ, without repeats).
    """

    def __init__(self, bank: ViewBank | str | Path, sampler: SamplerName = "area_uniform"):
        self.bank = bank if isinstance(bank, ViewBank) else load_bank(bank)
        super().__init__(self.bank.name, float(self.bank.meta["radius_m"]))
        self._directions = self.bank.views.directions
        if sampler not in SAMPLERS:
            raise ValueError(f"sampler: unknown {sampler!r}; expected one of {', '.join(SAMPLERS)}")
        self.sampler = sampler
        self._pools: dict[float, Views] = {}
        self._holdout: dict[int, Views] = {}

    def observe_at(self, directions: np.ndarray, radius_m: float) -> Views:
        """The nearest views of the bank's pool at ``radius_m`` (``formats.banks.load_pool``: the same
        dense directions, rendered there); the bank's own views at its radius."""
        if abs(radius_m - self.radius_m) < 1e-3:
            return self.observe(directions)
        key = round(float(radius_m), 3)
        if key not in self._pools:
            self._pools[key] = load_pool(self.bank, key)
        with self.stopwatch("render"):
            return self._pools[key][self.nearest(directions)]

    def nearest(self, directions: np.ndarray) -> np.ndarray:
        """Indices of the bank views nearest to (N, 3) directions."""
        directions = normalize(np.asarray(directions, np.float64).reshape(-1, 3))
        return np.argmax(directions @ self._directions.T, axis=1)

    def max_views(self) -> int:
        """The bank's distinct views: asking for more could only repeat them."""
        return len(self._directions)

    def observe(self, directions: np.ndarray) -> Views:
        with self.stopwatch("render"):
            return self.bank.views[self.nearest(directions)]

    def candidates(self, count: int, rng: np.random.Generator) -> np.ndarray:
        return self.candidates_with(self.sampler, count, rng)

    def candidates_with(self, sampler: SamplerName, count: int, rng: np.random.Generator) -> np.ndarray:
        """``count`` candidates drawn with ``sampler`` (``candidates`` uses the environment's own)."""
        if sampler not in SAMPLERS:
            raise ValueError(f"sampler: unknown {sampler!r}; expected one of {', '.join(SAMPLERS)}")
        if count > len(self._directions):
            raise ValueError(f"{self.bank.path}: {count} candidates requested but the bank has only "
                             f"{len(self._directions)} views")  # fmt: skip
        if sampler == "area_uniform":
            return draw_from_pool(self._directions, count, rng)
        chosen: dict[int, None] = {}  # insertion-ordered set of bank indices
        while len(chosen) < count:
            for index in self.nearest(sample_polar_uniform(count, rng)):
                chosen.setdefault(int(index))
        return self._directions[list(chosen)[:count]]

    def eval_views(self) -> Views:
        return self.bank.eval_views

    def holdout_views(self, count: int) -> Views:
        """The bank's held-out grid (``formats.banks.load_holdout``: its ``holdout.npz``)."""
        if count not in self._holdout:
            self._holdout[count] = load_holdout(self.bank, count)
        return self._holdout[count]

    def mesh(self) -> tuple[np.ndarray, np.ndarray]:
        return self.bank.vertices, self.bank.faces

    @property
    def object_scale(self) -> float:
        """The bank's object scale (``bank.json``: the bounding-box diagonal it was rendered at)."""
        return float(self.bank.meta["object_scale"])

    def describe(self) -> dict:
        return {"kind": "bank", "bank": str(self.bank.path), "sampler": self.sampler}
