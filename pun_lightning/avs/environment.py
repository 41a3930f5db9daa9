"""Where views come from: an environment returns the observation of an object at requested viewpoints.

Two implementations of one protocol (``Environment``):

- ``BankEnvironment``: a pre-rendered view bank (``pun_lightning.avs.views``; made by
  ``python -m data_gen bank``). Candidates are drawn from the bank's dense directions and a request
  returns the nearest bank view, so a selection made from bank candidates is exact. Needs no bpy:
  this is what the training-time rollout callback uses.
- ``BlenderEnvironment``: renders on demand with ``data_gen.render.BlenderRenderer`` at exactly the
  requested poses; candidates are fresh directions from a sampler (area-uniform by default). The
  default for evaluation of a mesh file.

Cameras always look at the origin from ``radius_m`` (``pun_lightning.geometry.look_at``).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Protocol

import numpy as np

from pun_lightning.avs.views import ViewBank, Views, load_bank
from pun_lightning.geometry import DEFAULT_RADIUS_M, eval_c2w, look_at_directions, normalize
from pun_lightning.geometry.samplers import SamplerName, sample_directions


class Environment(Protocol):
    """One object to look at.

    Attributes:
        name: the object's name (``category/instance_id``).
        radius_m: camera distance.
        render_s: seconds spent producing observations so far (rendering or bank look-ups).
    """

    name: str
    radius_m: float
    render_s: float

    def observe(self, directions: np.ndarray) -> Views:
        """Observations at (N, 3) directions (the returned poses are the ones actually used)."""
        ...

    def candidates(self, count: int, rng: np.random.Generator) -> np.ndarray:
        """(count, 3) candidate directions drawn with ``rng``."""
        ...

    def eval_views(self) -> Views:
        """The 40 evaluation views (ground truth for image metrics)."""
        ...

    def mesh(self) -> tuple[np.ndarray, np.ndarray]:
        """The normalised mesh: (V, 3) vertices, (F, 3) faces (for coverage and mesh metrics)."""
        ...

    def describe(self) -> dict:
        """What a selection log records to rebuild this environment."""
        ...


class BankEnvironment:
    """An environment backed by a view bank (no rendering)."""

    kind = "bank"

    def __init__(self, bank: ViewBank | str | Path):
        self.bank = bank if isinstance(bank, ViewBank) else load_bank(bank)
        self.name = self.bank.name
        self.radius_m = float(self.bank.meta["radius_m"])
        self.render_s = 0.0
        self._directions = self.bank.views.directions

    def nearest(self, directions: np.ndarray) -> np.ndarray:
        """Indices of the bank views nearest to (N, 3) directions."""
        directions = normalize(np.asarray(directions, np.float64).reshape(-1, 3))
        return np.argmax(directions @ self._directions.T, axis=1)

    def observe(self, directions: np.ndarray) -> Views:
        clock = time.perf_counter()
        views = self.bank.views[self.nearest(directions)]
        self.render_s += time.perf_counter() - clock
        return views

    def candidates(self, count: int, rng: np.random.Generator) -> np.ndarray:
        if count > len(self._directions):
            raise ValueError(f"{self.bank.path}: {count} candidates requested but the bank has only "
                             f"{len(self._directions)} views")  # fmt: skip
        return self._directions[rng.choice(len(self._directions), size=count, replace=False)]

    def eval_views(self) -> Views:
        return self.bank.eval_views

    def mesh(self) -> tuple[np.ndarray, np.ndarray]:
        return self.bank.vertices, self.bank.faces

    def describe(self) -> dict:
        return {"kind": self.kind, "bank": str(self.bank.path)}


class BlenderEnvironment:
    """Renders one object on demand with Blender (imports bpy on construction).

    Args:
        ref: the object (``data_gen.objects.sources.ObjectRef``), or a path to a mesh file.
        render: ``data_gen.settings.RenderSettings`` (those of the model's training data).
        radius_m: camera distance.
        sampler: candidate sampler (``area_uniform``, or the reference's ``polar_uniform``).
        seed: Cycles seed of the observations.
    """

    kind = "blender"

    def __init__(self, ref, render=None, radius_m: float = DEFAULT_RADIUS_M, sampler: SamplerName = "area_uniform",
                 seed: int = 0):  # fmt: skip
        from data_gen.objects.sources import ObjectRef, mesh_file_object
        from data_gen.render import BlenderRenderer
        from data_gen.settings import RenderSettings

        self.ref = ref if isinstance(ref, ObjectRef) else mesh_file_object(ref)
        self.settings = render or RenderSettings()
        self.renderer = BlenderRenderer(self.settings)
        self.renderer.load(self.ref)
        self.name = self.ref.name
        self.radius_m = radius_m
        self.sampler = sampler
        self.seed = seed
        self.render_s = 0.0
        self._eval: Views | None = None

    def render(self, c2w: np.ndarray) -> Views:
        clock = time.perf_counter()
        batch = self.renderer.render(c2w, seed=self.seed)
        self.render_s += time.perf_counter() - clock
        return Views(batch.c2w, batch.rgba, batch.depth, batch.intrinsics)

    def observe(self, directions: np.ndarray) -> Views:
        return self.render(look_at_directions(normalize(np.asarray(directions, np.float64).reshape(-1, 3)),
                                              self.radius_m))  # fmt: skip

    def candidates(self, count: int, rng: np.random.Generator) -> np.ndarray:
        return sample_directions(self.sampler, count, rng)

    def eval_views(self) -> Views:
        if self._eval is None:
            self._eval = self.render(eval_c2w(self.radius_m))
        return self._eval

    def mesh(self) -> tuple[np.ndarray, np.ndarray]:
        return self.renderer.mesh_arrays()

    def describe(self) -> dict:
        return {"kind": self.kind, "object": str(self.ref.path or self.ref.name), "render": vars(self.settings)}

    def close(self) -> None:
        self.renderer.close()


def open_environment(target: str | Path, **blender_options) -> Environment:
    """A bank folder → ``BankEnvironment``; a mesh file → ``BlenderEnvironment``."""
    from pun_lightning.avs.views import is_bank

    path = Path(target)
    if is_bank(path):
        return BankEnvironment(path)
    if path.is_file():
        return BlenderEnvironment(path, **blender_options)
    raise FileNotFoundError(f"--object {target}: neither a view bank folder nor a mesh file")
