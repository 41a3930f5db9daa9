"""``BlenderEnvironment``: selection's ``Environment`` rendered on demand with ``data_gen``'s Blender renderer.

Here, in the top layer, because it joins the two sides: the protocol of ``pun_lightning.avs`` and
the renderer of ``data_gen.render`` (the only module that imports bpy; it is imported when a
``BlenderEnvironment`` is made).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from data_gen.objects.sources import ObjectRef, mesh_file_object
from data_gen.settings import RenderSettings
from pun_lightning.avs.environment import BankEnvironment, Environment, EnvironmentBase
from pun_lightning.formats.banks import is_bank
from pun_lightning.geometry import (
    DEFAULT_OBJECT_SCALE,
    DEFAULT_RADIUS_M,
    eval_c2w,
    holdout_c2w,
    look_at_directions,
    normalize,
)
from pun_lightning.geometry.samplers import SamplerName, sample_directions
from pun_lightning.views import Views

#: The most views one selection renders on demand (about 20 ms a frame at 128 px on a CPU, plus UPNet).
MAX_RENDERED_VIEWS = 1000


class BlenderEnvironment(EnvironmentBase):
    """Renders one object on demand with Blender at exactly the requested poses.

    Args:
        ref: the object (``data_gen.objects.sources.ObjectRef``), or a path to a mesh file.
        render: the Blender settings (those of the model's training data).
        radius_m: camera distance.
        sampler: candidate sampler (``area_uniform``, or the reference's ``polar_uniform``).
        seed: Cycles seed of the observations.
        object_scale: the bounding-box diagonal a mesh file is scaled to (that of the model's training
            data; an ``ObjectRef`` keeps its own ``scale``).
    """

    def __init__(self, ref: ObjectRef | str | Path, render: RenderSettings | None = None,
                 radius_m: float = DEFAULT_RADIUS_M, sampler: SamplerName = "area_uniform", seed: int = 0,
                 object_scale: float = DEFAULT_OBJECT_SCALE):  # fmt: skip
        from data_gen.render import BlenderRenderer  # bpy loads here, not when selection is imported

        self.ref = ref if isinstance(ref, ObjectRef) else dataclasses.replace(mesh_file_object(ref), scale=object_scale)
        super().__init__(self.ref.name, radius_m)
        self.settings = render or RenderSettings()
        self.renderer = BlenderRenderer(self.settings)
        self.renderer.load(self.ref)
        self.sampler = sampler
        self.seed = seed
        self._eval: Views | None = None
        self._holdout: dict[int, Views] = {}

    def observe_poses(self, c2w: np.ndarray) -> Views:
        """Renders at exactly the poses given."""
        with self.stopwatch("render"):
            return self.renderer.render(c2w, seed=self.seed)

    def observe(self, directions: np.ndarray) -> Views:
        return self.observe_at(directions, self.radius_m)

    def observe_at(self, directions: np.ndarray, radius_m: float) -> Views:
        directions = normalize(np.asarray(directions, np.float64).reshape(-1, 3))
        return self.observe_poses(look_at_directions(directions, radius_m))

    def candidates(self, count: int, rng: np.random.Generator) -> np.ndarray:
        return self.candidates_with(self.sampler, count, rng)

    def candidates_with(self, sampler: SamplerName, count: int, rng: np.random.Generator) -> np.ndarray:
        return sample_directions(sampler, count, rng)

    def max_views(self) -> int:
        return MAX_RENDERED_VIEWS

    def eval_views(self) -> Views:
        if self._eval is None:
            self._eval = self.observe_poses(eval_c2w(self.radius_m))
        return self._eval

    def holdout_views(self, count: int) -> Views:
        """The held-out grid, rendered at exactly its poses (once per count)."""
        if count not in self._holdout:
            self._holdout[count] = self.observe_poses(holdout_c2w(self.radius_m, count, self.name))
        return self._holdout[count]

    def mesh(self) -> tuple[np.ndarray, np.ndarray]:
        return self.renderer.mesh_arrays()

    @property
    def object_scale(self) -> float:
        """The bounding-box diagonal the object is rendered at."""
        return float(self.ref.scale)

    def describe(self) -> dict:
        return {"kind": "blender", "object": str(self.ref.path or self.ref.name), "render": vars(self.settings),
                "object_scale": self.ref.scale, "sampler": self.sampler}  # fmt: skip

    def close(self) -> None:
        self.renderer.close()


def open_environment(target: str | Path, sampler: SamplerName = "area_uniform", **blender_options) -> Environment:
    """A bank folder → ``BankEnvironment``; a mesh file → ``BlenderEnvironment``."""
    path = Path(target)
    if is_bank(path):
        return BankEnvironment(path, sampler)
    if path.is_file():
        return BlenderEnvironment(path, sampler=sampler, **blender_options)
    raise FileNotFoundError(f"--object {target}: neither a view bank folder nor a mesh file")
