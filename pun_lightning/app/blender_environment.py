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
from pun_lightning.formats.banks import BANK_JSON, BankError, is_bank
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

    exact_poses = True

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


class RenderedBankEnvironment(BlenderEnvironment):
    """A view bank's object with its observations rendered on demand: fresh candidates at every step.

    A bank's candidates are its own dense views, so every step of a selection chooses among the same
    directions and a direction between them snaps to the nearest. Here the candidates are drawn fresh
    from the sampler at every step, as the paper draws them, and only the chosen views are rendered, at
    exactly the requested pose: with the bank's render settings, seed and camera distance, UPNet's
    image at the bank's samples and the RGBA a reconstruction trains on at its ``field_samples``
    (``data_gen.bank.render_observations``: the pixels a bank view of that pose would hold). The
    ground truth is the bank's: its evaluation views, held-out grid, mesh and object scale.

    The object is found again in the bank's data config (``bank.json``'s ``data_config``, a path from
    the working directory), and refused naming the key when it is not the object the bank holds.
    """

    def __init__(self, bank: str | Path, sampler: SamplerName = "area_uniform"):
        from data_gen.bank import read_data_config
        from data_gen.plan import plan_chunks

        self.truth = BankEnvironment(bank)  # the ground truth: the bank's evaluation views, grid and mesh
        self.bank = self.truth.bank
        meta = self.bank.meta
        data_config = meta.get("data_config")
        if not data_config or not Path(data_config).is_file():
            raise BankError(f"{self.bank.path / BANK_JSON}: data_config {data_config!r} is not a file here; "
                            "candidates: rendered renders the bank's object from it (run from the folder the "
                            "bank was made in)")  # fmt: skip
        refs = {ref.name: ref for chunk in plan_chunks(read_data_config(data_config)) for ref in chunk.refs}
        ref = refs.get(self.bank.name)
        if ref is None or abs(ref.scale - self.truth.object_scale) > 1e-9:
            found = "no such object" if ref is None else f"object_scale {ref.scale}, the bank's {meta['object_scale']}"
            raise BankError(f"{self.bank.path / BANK_JSON}: object {self.bank.name!r} of data_config {data_config}: "
                            f"{found}; the bank was made from another data config")  # fmt: skip
        render = RenderSettings(**meta["render"])
        super().__init__(ref, render, self.truth.radius_m, sampler, seed=int(meta["seed"]))
        self.field_samples = meta.get("field_samples")

    def observe_poses(self, c2w: np.ndarray) -> Views:
        from data_gen.bank import render_observations

        with self.stopwatch("render"):
            return render_observations(self.renderer, c2w, self.seed, self.field_samples)

    def eval_views(self) -> Views:
        return self.truth.eval_views()

    def holdout_views(self, count: int) -> Views:
        return self.truth.holdout_views(count)

    def mesh(self) -> tuple[np.ndarray, np.ndarray]:
        return self.truth.mesh()

    @property
    def object_scale(self) -> float:
        return self.truth.object_scale

    def describe(self) -> dict:
        return {"kind": "rendered-bank", "bank": str(self.bank.path), "sampler": self.sampler}


def open_environment(target: str | Path, sampler: SamplerName = "area_uniform", **blender_options) -> Environment:
    """A bank folder → ``BankEnvironment``; a mesh file → ``BlenderEnvironment``."""
    path = Path(target)
    if is_bank(path):
        return BankEnvironment(path, sampler)
    if path.is_file():
        return BlenderEnvironment(path, sampler=sampler, **blender_options)
    raise FileNotFoundError(f"--object {target}: neither a view bank folder nor a mesh file")
