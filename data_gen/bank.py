"""View banks: the pre-rendered environments of validation/test objects (format: ``pun_lightning.formats.banks``).

    python -m data_gen bank --config configs/bank/quickstart.yaml

A bank config names the NUM data config its objects come from, so the objects, the split
assignment, the render settings (resolution, samples, lighting, colour space) and the camera radius
are those the model was trained on. For each object of ``split`` (at most ``max_objects``, one
category at a time) it renders ``num_views`` Fibonacci directions and the 40 evaluation views, and
stores the normalised mesh, in ``<out_dir>/<category>__<instance_id>/``. Existing banks are kept, so
a killed run resumes; a broken object is reported in ``<out_dir>/banks.json`` and skipped.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import time
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from data_gen.config import config_from_dict as dataset_config_from_dict
from data_gen.objects.sources import ObjectLoadError
from data_gen.plan import plan_chunks
from data_gen.settings import LIGHTING_PRESETS
from pun_lightning.formats.banks import (
    BANK_JSON,
    HOLDOUT_NPZ,
    BankError,
    across_categories,
    bank_folder_name,
    incomplete_bank,
    is_bank,
    pool_file,
    save_bank,
    save_holdout,
    save_pool,
)
from pun_lightning.formats.records import write_json_atomic
from pun_lightning.formats.shards import SPLITS
from pun_lightning.geometry import eval_c2w, fibonacci_sphere, holdout_c2w, look_at_directions
from pun_lightning.settings import read_yaml, unknown_keys
from pun_lightning.views import Views

INDEX_FILE = "banks.json"


@dataclasses.dataclass(frozen=True)
class BankConfig:
    """View banks of one split of a NUM data config.

    Attributes:
        out_dir: folder of the banks.
        data_config: the NUM data config (YAML) whose objects, splits, render settings and radius are used.
        split: which split's objects (``val``, ``test``, ``heldout``, ``train``).
        max_objects: at most this many objects (None: all of the split), taken one category at a time
            (``pun_lightning.formats.banks.across_categories``), as ``evaluate`` takes them.
        num_views: dense Fibonacci directions per object.
        seed: Cycles sampling seed of the bank renders.
        eval_samples: Cycles samples of the 40 evaluation views only (None: the data config's). They are
            the ground truth every reconstruction is scored against, so their sampling noise caps the
            score of a perfect one: at the quickstart's 4 samples a 4-sample render is only 31.2 dB
            (26.7–37.2 over six validation objects) from a 256-sample render of the same pose
            (studies/backbones/README.md).
            The candidate views keep the data config's samples: they are what UPNet sees.
        field_samples: Cycles samples of the candidates' RGBA, the images a reconstruction trains on
            (None: the data config's). UPNet's input (the bank's ``image``) stays the render at the data
            config's samples, the input it was trained on: each candidate is rendered twice. At 4
            samples the training images cap a perfect reconstruction at 30.8 dB; at 32, 43.6
            (studies/instrument/README.md). View pools are rendered the same way.
        resolution_px: render the bank at this resolution instead of the data config's (the paper
            scores its reconstructions at 512 px; UPNet still sees each view resized to its input, by
            its own transform). None: the resolution the model was trained on.
        lighting: render the bank under this ``data_gen.settings.LIGHTING_PRESETS`` preset instead of
            the data config's: ``num_light`` is the paper's NUM-light test variant (PROTOCOL §5), an
            evaluation the model was not trained for. None: the data config's.
        radius_m: put the cameras at this distance instead of the data config's: 1.8213 (2.732 / 1.5)
            is the paper's NUM-cam-dist variant. Candidates and evaluation views move together; the
            object, its scale and the field of view stay. None: the data config's.
        device: render on this Cycles device (``CPU``, ``GPU``) instead of the data config's; a GPU that
            Cycles cannot find stops the run naming it. Cycles samples differently in the last bits on
            a GPU; the bank records the device it used, and a bank rendered on either is reused by the
            other (where a bank is rendered is a matter of time, not of the protocol: ``_check_reusable``).
        pool_radii: render the same dense directions again at each of these camera distances, as the
            bank's view pools (``pool-r<R>.npz``; ``pun_lightning.formats.banks``): the radius a method
            observes at when it is not the bank's (the reference's baselines at 2,
            ``pun_lightning.avs.plans``). Rendered once per bank and shared by every method and
            seed; adding a radius to a config whose banks exist renders only the new pools.
        holdout_views: render a second evaluation grid of this many views (``holdout.npz``;
            ``pun_lightning.geometry.holdout_c2w``: a Fibonacci lattice under the object's own random
            rotation, at the bank's radius, with the evaluation views' samples), that no method can
            align with and no bank offers as candidates; evaluate scores it with its own
            ``holdout_views``. None: none. Like the pools, adding it to a config whose banks exist
            renders only the grids; a grid of another size is refused (``--overwrite`` renders it again).
    """

    out_dir: str
    data_config: str
    split: str = "val"
    max_objects: int | None = None
    num_views: int = 1024
    seed: int = 0
    resolution_px: int | None = None
    eval_samples: int | None = None
    field_samples: int | None = None
    lighting: str | None = None
    radius_m: float | None = None
    device: str | None = None
    pool_radii: list[float] = dataclasses.field(default_factory=list)
    holdout_views: int | None = None

    def __post_init__(self) -> None:
        bad = [radius for radius in self.pool_radii if not (isinstance(radius, (int, float)) and radius > 0)]
        if bad:
            raise ValueError(f"pool_radii: {bad} are not positive camera distances")
        if self.lighting is not None and self.lighting not in LIGHTING_PRESETS:
            raise ValueError(f"lighting: unknown preset {self.lighting!r}; known: {', '.join(LIGHTING_PRESETS)} "
                             "(or null for the data config's)")  # fmt: skip
        if self.device not in (None, "CPU", "GPU"):
            raise ValueError(f"device must be 'CPU', 'GPU' or null (the data config's), got {self.device!r}")
        if self.radius_m is not None and not self.radius_m > 0:
            raise ValueError(f"radius_m must be a positive distance or null, got {self.radius_m}")
        if self.holdout_views is not None and not (isinstance(self.holdout_views, int) and self.holdout_views >= 1):
            raise ValueError(f"holdout_views must be a positive number of views or null, got {self.holdout_views!r}")
        if self.field_samples is not None and self.field_samples < 1:
            raise ValueError(f"field_samples must be a positive sample count or null, got {self.field_samples}")
        if self.eval_samples is not None and self.eval_samples < 1:
            raise ValueError(f"eval_samples must be a positive sample count or null, got {self.eval_samples}")
        if self.resolution_px is not None and self.resolution_px < 1:
            raise ValueError(f"resolution_px must be a positive pixel count or null, got {self.resolution_px}")
        if self.split not in SPLITS:
            raise ValueError(f"split: unknown split {self.split!r}; expected one of {SPLITS}")
        if self.num_views < 1:
            raise ValueError(f"num_views must be positive, got {self.num_views}")


def read_data_config(path: str | Path):
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"data_config: {path} does not exist")
    return dataset_config_from_dict(read_yaml(path))


def _without_device(settings: dict[str, Any]) -> dict[str, Any]:
    """``settings`` without the render device: where a bank was rendered is not what it holds."""
    render = {key: value for key, value in (settings.get("render") or {}).items() if key != "device"}
    return {**settings, "render": render} if "render" in settings else settings


def _check_reusable(path: Path, expected: dict[str, Any], overwrite: bool) -> bool:
    """Whether the complete bank at ``path`` was made with ``expected`` settings (then it is kept).

    A bank made otherwise raises ``FolderInUseError`` naming the keys that differ, or, with
    ``overwrite``, is removed (and returns False, to be rendered again).
    """
    try:
        meta = json.loads((path / BANK_JSON).read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise BankError(f"{path / BANK_JSON}: not valid JSON ({error}); remove the folder to render it again") from None
    differing = sorted(key for key, value in _without_device(expected).items()
                       if _without_device(json.loads(json.dumps(meta))).get(key) != value)  # fmt: skip
    if not differing:
        return True
    if not overwrite:
        from data_gen.shards import FolderInUseError  # deferred: data_gen.shards loads torch and webdataset

        raise FolderInUseError(f"{path}: a bank made with other settings (keys {differing} differ); remove it, "
                               "use another out_dir, or --overwrite to render it again")  # fmt: skip
    shutil.rmtree(path)
    return False


def make_banks(config: BankConfig, progress: bool = True, overwrite: bool = False) -> dict[str, Any]:
    """Render the banks (keeping complete ones made with the same settings); returns the index written to
    ``banks.json``. ``overwrite`` renders again the banks made with other settings."""
    from data_gen.render import BlenderRenderer  # bpy only where rendering happens

    data = read_data_config(config.data_config)
    if config.resolution_px is not None:
        data = dataclasses.replace(data, render=dataclasses.replace(data.render, resolution_px=config.resolution_px))
    if config.lighting is not None:
        data = dataclasses.replace(data, render=dataclasses.replace(data.render, lighting=config.lighting))
    if config.radius_m is not None:
        data = dataclasses.replace(data, radius_m=config.radius_m)
    if config.device is not None:
        data = dataclasses.replace(data, render=dataclasses.replace(data.render, device=config.device))
    refs = [ref for chunk in plan_chunks(data) if chunk.split == config.split for ref in chunk.refs]
    if not refs:
        raise ValueError(f"{config.data_config}: split {config.split!r} has no objects")
    if config.max_objects is not None:  # one category at a time, as evaluate takes them
        chosen = set(across_categories([ref.name for ref in refs])[: config.max_objects])
        refs = [ref for ref in refs if ref.name in chosen]
    out = Path(config.out_dir)
    _check_index(out / INDEX_FILE)
    out.mkdir(parents=True, exist_ok=True)
    dense_directions = fibonacci_sphere(config.num_views)
    dense = look_at_directions(dense_directions, data.radius_m)
    eval_poses = eval_c2w(data.radius_m)
    banks, failures = [], []
    iterator = refs
    if progress:
        from tqdm import tqdm

        iterator = tqdm(refs, desc="banks", unit="obj")
    renderer = None
    try:
        for ref in iterator:
            path = out / bank_folder_name(ref.category, ref.instance_id)
            settings = {
                "object": {"name": ref.name, "category": ref.category, "instance_id": ref.instance_id,
                           "source": ref.source},
                "radius_m": data.radius_m,
                "object_scale": ref.scale,
                "fov_deg": data.render.fov_deg,
                "resolution_px": data.render.resolution_px,
                "render": dataclasses.asdict(data.render),
                "sampler": {"name": "fibonacci", "count": config.num_views},
                "seed": config.seed,
            }  # fmt: skip
            if config.eval_samples is not None:  # recorded only when set: older banks stay reusable
                settings["eval_samples"] = config.eval_samples
            if config.field_samples is not None:
                settings["field_samples"] = config.field_samples
            if is_bank(path) and _check_reusable(path, json.loads(json.dumps(settings)), overwrite):
                missing = [radius for radius in config.pool_radii if not (path / pool_file(radius)).is_file()]
                holdout = _holdout_missing(path, config.holdout_views, overwrite)
                if missing or holdout:
                    renderer = renderer or BlenderRenderer(data.render)
                    try:
                        renderer.load(ref)
                    except ObjectLoadError as error:
                        failures.append({"object": ref.name, "reason": str(error)})
                        continue
                    _render_pools(renderer, path, dense_directions, missing, config.seed, config.field_samples)
                    if holdout:
                        _render_holdout(renderer, path, config, data.radius_m, ref.name)
                banks.append(path.name)
                continue
            if path.exists():
                # an incomplete bank (or another folder): named, not rendered only to be refused by the final
                # rename (that left a .tmp folder, on every rerun); --overwrite renders an incomplete one again
                reason = incomplete_bank(path)
                if overwrite and reason is not None:
                    shutil.rmtree(path)
                else:
                    reason = reason or "a folder that is not a view bank is in the way; move it"
                    failures.append({"object": ref.name, "reason": f"{path}: {reason}"})
                    continue
            renderer = renderer or BlenderRenderer(data.render)
            clock = time.perf_counter()
            try:
                renderer.load(ref)
            except ObjectLoadError as error:
                failures.append({"object": ref.name, "reason": str(error)})
                continue
            views = render_observations(renderer, dense, config.seed, config.field_samples)
            eval_views = renderer.render(eval_poses, seed=config.seed, samples=config.eval_samples)
            vertices, faces = renderer.mesh_arrays()
            meta = {**settings, "data_config": str(config.data_config),
                    "render_s": round(time.perf_counter() - clock, 3)}  # fmt: skip
            save_bank(path, meta, views, eval_views, vertices, faces)
            _render_pools(renderer, path, dense_directions, config.pool_radii, config.seed, config.field_samples)
            if config.holdout_views is not None:
                _render_holdout(renderer, path, config, data.radius_m, ref.name)
            banks.append(path.name)
    finally:
        if renderer is not None:
            renderer.close()
    index = {"config": dataclasses.asdict(config), "banks": banks, "failures": failures}
    write_json_atomic(out / INDEX_FILE, index)  # evaluate's stages rewrite it, several processes at once
    return index


def render_observations(renderer, poses, seed: int, field_samples: int | None):
    """The observations at ``poses`` as a bank holds them: one render, or with ``field_samples`` the RGBA
    and depth of a render at that many samples beside UPNet's ``image`` of the render at the data config's
    samples (a bank's candidates and pools; ``RenderedBankEnvironment``'s observations)."""
    views = renderer.render(poses, seed=seed)
    if field_samples is None or field_samples == renderer.settings.samples:
        return views
    clean = renderer.render(poses, seed=seed, samples=field_samples)
    return Views(views.c2w, clean.rgba, clean.depth, views.intrinsics, views.image)


def _render_pools(renderer, path: Path, directions, radii: list[float], seed: int,
                  field_samples: int | None = None) -> None:  # fmt: skip
    """Render the loaded object's view pools at ``radii`` into the bank at ``path``."""
    for radius in radii:
        save_pool(path, radius, render_observations(renderer, look_at_directions(directions, radius), seed,
                                                   field_samples))  # fmt: skip


def _check_index(path: Path) -> None:
    """Refuse a ``banks.json`` that is not a bank run's index (a user's file of that name): it would be
    replaced by this run's."""
    if not path.exists():
        return
    try:
        index = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        index = None
    if not (isinstance(index, dict) and {"config", "banks", "failures"} <= set(index)):
        from data_gen.shards import FolderInUseError  # deferred: data_gen.shards loads torch and webdataset

        raise FolderInUseError(f"{path}: not the index of a bank run (it lacks config, banks and failures); "
                               "nothing was written: give the banks another out_dir")  # fmt: skip


def _holdout_missing(path: Path, count: int | None, overwrite: bool) -> bool:
    """Whether the bank at ``path`` needs its held-out grid of ``count`` views rendered: it has none, or
    (with ``overwrite``) one of another size. One of another size without ``overwrite`` is refused."""
    if count is None:
        return False
    target = path / HOLDOUT_NPZ
    if not target.is_file():
        return True
    try:
        with np.load(target) as data:
            found = len(data["c2w"])
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as error:
        raise BankError(f"{target}: cannot be read ({error}); remove it and run the bank config again") from None
    if found == count:
        return False
    if not overwrite:
        from data_gen.shards import FolderInUseError  # deferred: data_gen.shards loads torch and webdataset

        raise FolderInUseError(f"{target}: a held-out grid of {found} views, the config asks for holdout_views: "
                               f"{count}; remove it, or --overwrite to render it again")  # fmt: skip
    return True


def _render_holdout(renderer, path: Path, config: BankConfig, radius_m: float, name: str) -> None:
    """Render the loaded object's held-out evaluation grid into the bank at ``path`` (the evaluation views'
    samples and seed: it is ground truth as they are)."""
    poses = holdout_c2w(radius_m, config.holdout_views, name)
    save_holdout(path, renderer.render(poses, seed=config.seed, samples=config.eval_samples))


def bank_config_from_yaml(path: str | Path, **overrides: Any) -> BankConfig:
    """A ``BankConfig`` from a YAML file; unknown keys raise naming the file and key."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"bank_config: {path} does not exist")
    data = {**(read_yaml(path) or {}), **overrides}
    unknown_keys(BankConfig, data, str(path))
    return BankConfig(**data)
