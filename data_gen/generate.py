"""NUM dataset generation: objects → renders → single-view synthesis → UMaps → WebDataset shards.

For each object and each input view (the canonical nside-2 anchors, PROTOCOL §1): render the input,
render its anchor views for every configured nside, synthesise those anchors from the input view
alone, and compare (PSNR, SSIM, MSE, LPIPS; ``pun_lightning.metrics``). One sample per (object, view),
keys in ``data_gen.schema``.

Work is planned as *chunks*: the objects of one split, in a seeded order, ``objects_per_shard`` at a
time; chunk ``c`` of split ``s`` becomes shard ``s-<c>.tar``. The plan depends only on the config,
so ``--shard-index i --num-shards n`` (a cluster job array) takes every n-th chunk with no
coordination, and ``--workers N`` runs chunks in N local processes, one Blender each. A shard is
written to ``<name>.tmp`` and renamed when complete, after its sidecar ``<name>.json`` (objects,
sample count, failures, SHA-256); a chunk whose shard and sidecar exist is done and skipped on a
re-run, so a killed run resumes with the same samples and no truncated tar. When every chunk of the
plan is done, ``manifest.json`` is written (``merge`` rewrites it from the sidecars).

The shards are written with ``webdataset.TarWriter`` (what ``ShardWriter`` uses underneath) because
shard boundaries follow chunks of objects, not sample counts, and each goes through a temporary name.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import importlib
import json
import multiprocessing
import os
import platform
import queue
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch
import webdataset

from data_gen import schema
from data_gen.objects.sources import ObjectRef, mesh_folder_objects, procedural_objects, shapenet_objects
from data_gen.settings import RenderSettings
from data_gen.splits import SplitConfig, assign_split, unit_hash
from pun_lightning.geometry import DEFAULT_RADIUS_M, canonical_anchors, check_nside, look_at_directions, view_anchors
from pun_lightning.metrics import ImageMetrics

GENERATION_FILE = "generation.json"
MANIFEST_FILE = "manifest.json"
NUM_INPUT_VIEWS = 48  # the canonical nside-2 anchor set
INPUT_SEED, GROUND_TRUTH_SEED = 0, 1  # Cycles seeds of input renders and of anchor ground truth


@dataclasses.dataclass(frozen=True)
class ObjectsConfig:
    """Which objects to use.

    Attributes:
        source: ``procedural`` (built in), ``shapenet`` (a ShapeNetCore v2 folder) or ``meshes`` (a folder
            of OBJ/GLB/PLY/STL files, one sub-folder per category).
        root: the folder, for ``shapenet`` and ``meshes``.
        categories: categories to use (None: all the source has).
        instances_per_category: procedural instances per category; for ``shapenet``, at most this many
            models per category (0: all).
        seed: procedural seed.
    """

    source: Literal["procedural", "shapenet", "meshes"] = "procedural"
    root: str | None = None
    categories: tuple[str, ...] | None = None
    instances_per_category: int = 4
    seed: int = 0

    def refs(self) -> list[ObjectRef]:
        """The objects, sorted by category and instance id."""
        categories = list(self.categories) if self.categories is not None else None
        if self.source == "procedural":
            return procedural_objects(categories, self.instances_per_category, self.seed)
        if self.root is None:
            raise ValueError(f"objects.root: the {self.source!r} source needs a folder (objects.root: /path/to/data)")
        if self.source == "shapenet":
            return shapenet_objects(self.root, categories, self.instances_per_category or None)
        if self.source == "meshes":
            return mesh_folder_objects(self.root, categories)
        raise ValueError(f"objects.source: unknown source {self.source!r}; expected procedural, shapenet or meshes")


@dataclasses.dataclass(frozen=True)
class GenerateConfig:
    """A NUM dataset.

    Attributes:
        out_dir: folder of the shards, sidecars and manifest.
        objects: the objects.
        render: Blender settings (resolution, samples, lighting, device, ...).
        splits: train/val/test/held-out assignment.
        input_views: indices into the 48 canonical nside-2 anchors used as input views (None: all 48).
        radius_m: camera distance (2.732; the NUM-cam-dist variant uses 2.732 / 1.5).
        nsides: HEALPix resolutions of the UMaps (1, 2, 3 → 12, 48, 108 anchors); several may be stored.
        lpips_weights: local LPIPS-VGG weights; None leaves LPIPS out (the manifest says why).
        synthesizer: class path of the single-view synthesizer (``data_gen.synthesize`` protocol).
        synthesizer_args: keyword arguments of the synthesizer.
        objects_per_shard: objects per chunk (= per shard).
    """

    out_dir: str
    objects: ObjectsConfig = dataclasses.field(default_factory=ObjectsConfig)
    render: RenderSettings = dataclasses.field(default_factory=RenderSettings)
    splits: SplitConfig = dataclasses.field(default_factory=SplitConfig)
    input_views: tuple[int, ...] | None = None
    radius_m: float = DEFAULT_RADIUS_M
    nsides: tuple[int, ...] = (2,)
    lpips_weights: str | None = None
    synthesizer: str = "data_gen.synthesize.DepthSplatSynthesizer"
    synthesizer_args: dict[str, Any] = dataclasses.field(default_factory=dict)
    objects_per_shard: int = 8

    def __post_init__(self) -> None:
        for nside in self.nsides:
            check_nside(nside)
        if not self.nsides:
            raise ValueError("nsides: at least one HEALPix resolution is needed, e.g. [2]")
        bad = [i for i in self.input_views or () if not 0 <= i < NUM_INPUT_VIEWS]
        if bad:
            raise ValueError(f"input_views: indices {bad} are outside 0..{NUM_INPUT_VIEWS - 1}")
        if self.objects_per_shard < 1:
            raise ValueError(f"objects_per_shard must be at least 1, got {self.objects_per_shard}")

    @property
    def view_indices(self) -> tuple[int, ...]:
        return tuple(self.input_views) if self.input_views is not None else tuple(range(NUM_INPUT_VIEWS))

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict (what ``generation.json`` and the manifest record)."""
        return json.loads(json.dumps(dataclasses.asdict(self), default=list))


@dataclasses.dataclass(frozen=True)
class Chunk:
    """A group of objects of one split that becomes one shard."""

    split: str
    index: int
    refs: tuple[ObjectRef, ...]

    @property
    def name(self) -> str:
        return schema.shard_name(self.split, self.index)


def plan_chunks(config: GenerateConfig) -> list[Chunk]:
    """Every chunk of the dataset, in a fixed order (split, then chunk index)."""
    by_split: dict[str, list[ObjectRef]] = {split: [] for split in schema.SPLITS}
    for ref in config.objects.refs():
        by_split[assign_split(ref.category, ref.instance_id, config.splits)].append(ref)
    chunks = []
    for split, refs in by_split.items():
        # A seeded order mixes categories within shards (better shuffling) and is stable.
        refs.sort(key=lambda ref: unit_hash(config.splits.seed, "order", ref.name))
        size = config.objects_per_shard
        chunks += [
            Chunk(split, start // size, tuple(refs[start : start + size])) for start in range(0, len(refs), size)
        ]
    return chunks


def load_class(path: str):
    """The class (or callable) at ``package.module.Name``."""
    module, _, name = path.rpartition(".")
    try:
        return getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError, ValueError) as error:
        raise ValueError(f"synthesizer: cannot import {path!r} ({error})") from error


class ObjectProcessor:
    """Renders, synthesises and scores the samples of one object; holds one Blender and one synthesizer."""

    def __init__(self, config: GenerateConfig):
        from data_gen.render import BlenderRenderer  # bpy only where rendering happens

        self.config = config
        self.renderer = BlenderRenderer(config.render)
        self.synthesizer = load_class(config.synthesizer)(**config.synthesizer_args)
        self.metrics = ImageMetrics(config.lpips_weights)
        self.timings = {"render": 0.0, "synthesis": 0.0, "metrics": 0.0, "writing": 0.0}
        directions = canonical_anchors(2)[list(config.view_indices)]
        self.input_poses = look_at_directions(directions, config.radius_m)
        self.anchor_poses = {
            nside: look_at_directions(view_anchors(directions, nside), config.radius_m) for nside in config.nsides
        }  # (V, K, 4, 4) per nside

    def samples(self, ref: ObjectRef) -> Iterator[dict[str, Any]]:
        """The object's samples, one per input view (raises ``ObjectLoadError`` for a broken object)."""
        from data_gen.synthesize import InputView

        clock = time.perf_counter()
        self.renderer.load(ref)
        inputs = self.renderer.render(self.input_poses, seed=INPUT_SEED)
        self.timings["render"] += time.perf_counter() - clock
        for position, view_index in enumerate(self.config.view_indices):
            clock = time.perf_counter()
            rgba = inputs.rgba[position]
            view = InputView(
                rgba[..., :3], rgba[..., 3], inputs.depth[position], inputs.c2w[position], inputs.intrinsics
            )
            meta = {
                "view_index": view_index,
                "category": ref.category,
                "instance_id": ref.instance_id,
                "source": ref.source,
                "frame": "z_up",
                "radius_m": self.config.radius_m,
            }
            sample: dict[str, Any] = {
                "__key__": schema.sample_key(ref.category, ref.instance_id, view_index),
                schema.IMAGE_KEY: schema.encode_png(inputs.rgb_white[position]),
                schema.POSE_KEY: schema.encode_npy(inputs.c2w[position]),
                schema.INTRINSICS_KEY: schema.encode_npy(inputs.intrinsics),
                schema.META_KEY: json.dumps(meta).encode(),
            }
            self.timings["writing"] += time.perf_counter() - clock
            for nside, poses in self.anchor_poses.items():
                clock = time.perf_counter()
                # Ground truth is rendered with another sampling seed than the input, so that every anchor,
                # anchor 0 (the input pose) included, compares against an independent render.
                truth = self.renderer.render(poses[position], seed=GROUND_TRUTH_SEED).rgb_white
                self.timings["render"] += time.perf_counter() - clock
                clock = time.perf_counter()
                synthesized = self.synthesizer(view, poses[position])
                self.timings["synthesis"] += time.perf_counter() - clock
                clock = time.perf_counter()
                values = self.metrics(torch.from_numpy(np.ascontiguousarray(synthesized)), torch.from_numpy(truth))
                self.timings["metrics"] += time.perf_counter() - clock
                clock = time.perf_counter()
                for metric, umap in values.items():
                    sample[schema.umap_key(metric, nside)] = schema.encode_npy(umap.numpy().astype(np.float32))
                self.timings["writing"] += time.perf_counter() - clock
            yield sample

    def write_chunk(self, chunk: Chunk, out_dir: Path, on_object=None) -> dict[str, Any]:
        """Write one shard (temporary name, then rename) and its sidecar; returns the sidecar.

        ``on_object(failed: bool)`` is called after each object (progress reporting)."""
        from data_gen.render import ObjectLoadError

        temporary = out_dir / (chunk.name + ".tmp")
        objects, failures, count = [], [], 0
        with webdataset.TarWriter(str(temporary)) as sink:
            for ref in chunk.refs:
                try:
                    samples = list(self.samples(ref))
                except ObjectLoadError as error:
                    failures.append({"object": ref.name, "reason": str(error)})
                    if on_object is not None:
                        on_object(True)
                    continue
                clock = time.perf_counter()
                for sample in samples:
                    sink.write(sample)
                self.timings["writing"] += time.perf_counter() - clock
                objects.append(ref.name)
                count += len(samples)
                if on_object is not None:
                    on_object(False)
        return finish_shard(
            temporary,
            out_dir,
            chunk,
            objects=objects,
            samples=count,
            failures=failures,
            metrics=list(self.metrics.available),
            lpips_unavailable_reason=self.metrics.lpips_unavailable_reason,
        )

    def close(self) -> None:
        self.renderer.close()


def finish_shard(temporary: Path, out_dir: Path, chunk: Chunk, **fields: Any) -> dict[str, Any]:
    """Checksum a completed temporary shard, write its sidecar, then rename the shard into place."""
    sidecar = {"shard": chunk.name, "split": chunk.split, "chunk": chunk.index, "sha256": _sha256(temporary),
               "versions": package_versions(), **fields}  # fmt: skip
    _write_json(out_dir / (chunk.name.removesuffix(".tar") + ".json"), sidecar)
    temporary.replace(out_dir / chunk.name)
    return sidecar


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as stream:
        for block in iter(lambda: stream.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _write_json(path: Path, data: Any) -> None:
    temporary = path.with_name(path.name + ".tmp")
    temporary.write_text(json.dumps(data, indent=2, sort_keys=True))
    temporary.replace(path)


def package_versions() -> dict[str, str]:
    """Versions of what shaped the data (bpy only when it is already imported)."""

    import healpy
    import torchmetrics

    import pun_lightning

    versions = {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "torch": torch.__version__,
        "torchmetrics": torchmetrics.__version__,
        "webdataset": getattr(webdataset, "__version__", "unknown"),
        "healpy": healpy.__version__,
        "pun_lightning": pun_lightning.__version__,
    }
    if "bpy" in sys.modules:
        versions["bpy"] = sys.modules["bpy"].app.version_string
    return versions


def chunk_done(chunk: Chunk, out_dir: Path) -> bool:
    """A chunk is done when its shard and sidecar both exist (the shard is renamed last)."""
    return (out_dir / chunk.name).is_file() and (out_dir / (chunk.name.removesuffix(".tar") + ".json")).is_file()


def _check_generation_file(config: GenerateConfig, out_dir: Path) -> None:
    """Record the config, or refuse to mix it with a different one already in ``out_dir``."""
    path = out_dir / GENERATION_FILE
    current = {"schema_version": schema.SCHEMA_VERSION, "config": config.to_dict()}
    current["config"].pop("out_dir")
    if path.is_file():
        recorded = json.loads(path.read_text())
        if recorded != current:
            differing = sorted(
                key
                for key in set(recorded.get("config", {})) | set(current["config"])
                if recorded.get("config", {}).get(key) != current["config"].get(key)
            )
            raise ValueError(
                f"{path}: this folder holds a dataset made with a different config (keys {differing} differ); "
                "use another out_dir, or the same config to resume"
            )
    else:
        _write_json(path, current)


# -- processes --------------------------------------------------------------------------------------

_WORKER: ObjectProcessor | None = None
_WORKER_ERROR: BaseException | None = None
_PROGRESS = None  # a multiprocessing queue of per-object events, in worker processes


def _init_worker(config: GenerateConfig, threads: int, progress) -> None:
    global _WORKER, _WORKER_ERROR, _PROGRESS
    torch.set_num_threads(threads)
    _PROGRESS = progress
    try:
        _WORKER = ObjectProcessor(
            dataclasses.replace(config, render=dataclasses.replace(config.render, threads=threads))
        )
    except Exception as error:  # reported by the first task; a failing initializer would be respawned forever
        _WORKER_ERROR = error


def _run_chunk(arguments: tuple[Chunk, str]) -> dict[str, Any]:
    chunk, out_dir = arguments
    if _WORKER is None:
        raise RuntimeError(f"a generation worker could not start: {_WORKER_ERROR!r}") from _WORKER_ERROR
    return _WORKER.write_chunk(chunk, Path(out_dir), on_object=_PROGRESS.put)


@contextlib.contextmanager
def _without_blender_script_paths() -> Iterator[None]:
    """Hide the folders that importing bpy adds to sys.path while processes are spawned.

    Spawned children start with the parent's sys.path; with Blender's ``scripts/modules`` on it,
    ``import bpy`` finds Blender's pure-Python ``bpy`` package before the bpy module itself.
    """
    saved = list(sys.path)
    sys.path[:] = [entry for entry in saved if f"{os.sep}bpy{os.sep}" not in entry]
    try:
        yield
    finally:
        sys.path[:] = saved


def generate(
    config: GenerateConfig, workers: int = 1, shard_index: int = 0, num_shards: int = 1, progress: bool = True
) -> dict[str, Any] | None:
    """Generate (or resume) this part of the dataset; returns the manifest once every chunk is done.

    Args:
        workers: local processes, each with its own Blender.
        shard_index, num_shards: this job's part of the plan (chunk ``c`` belongs to part ``c % num_shards``).
    """
    if not 0 <= shard_index < num_shards:
        raise ValueError(f"--shard-index must be in 0..{num_shards - 1}, got {shard_index}")
    if workers < 1:
        raise ValueError(f"--workers must be at least 1, got {workers}")
    out_dir = Path(config.out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    _check_generation_file(config, out_dir)
    chunks = plan_chunks(config)
    if not chunks:
        raise ValueError("the object source lists no objects")
    mine = [chunk for position, chunk in enumerate(chunks) if position % num_shards == shard_index]
    todo = [chunk for chunk in mine if not chunk_done(chunk, out_dir)]
    total_objects = sum(len(chunk.refs) for chunk in todo)

    from tqdm import tqdm

    bar = tqdm(total=total_objects, unit="obj", desc=f"part {shard_index + 1}/{num_shards}", disable=not progress)
    failed = 0

    def on_object(object_failed: bool) -> None:
        nonlocal failed
        failed += object_failed
        bar.update(1)
        bar.set_postfix(failed=failed, refresh=False)

    if workers == 1 or len(todo) <= 1:
        processor = ObjectProcessor(config)
        try:
            for chunk in todo:
                processor.write_chunk(chunk, out_dir, on_object)
        finally:
            processor.close()
    else:
        threads = max(1, (os.cpu_count() or 1) // workers)
        context = multiprocessing.get_context("spawn")  # one fresh Blender per process
        events = context.Queue()
        with _without_blender_script_paths():
            pool = context.Pool(workers, initializer=_init_worker, initargs=(config, threads, events))
        with pool:
            pending = pool.map_async(_run_chunk, [(chunk, str(out_dir)) for chunk in todo])
            while not pending.ready() or not events.empty():
                try:
                    on_object(events.get(timeout=0.2))
                except queue.Empty:
                    continue
            pending.get()  # re-raise a worker's exception
    bar.close()
    if all(chunk_done(chunk, out_dir) for chunk in chunks):
        return merge(out_dir)
    return None


def merge(out_dir: str | Path) -> dict[str, Any]:
    """Write ``manifest.json`` from the generation config and every chunk's sidecar.

    Raises:
        FileNotFoundError: the folder has no ``generation.json``, or a planned chunk is missing
            (the message names it and the part that makes it).
    """
    out_dir = Path(out_dir)
    generation_path = out_dir / GENERATION_FILE
    if not generation_path.is_file():
        raise FileNotFoundError(
            f"{generation_path}: missing; is {out_dir} a folder made by `python -m data_gen generate`?"
        )
    recorded = json.loads(generation_path.read_text())
    config = config_from_dict({**recorded["config"], "out_dir": str(out_dir)})
    chunks = plan_chunks(config)
    missing = [chunk.name for chunk in chunks if not chunk_done(chunk, out_dir)]
    if missing:
        raise FileNotFoundError(
            f"{out_dir}: {len(missing)} of {len(chunks)} shards are not done yet, e.g. {missing[:3]}"
        )
    sidecars = [json.loads((out_dir / (chunk.name.removesuffix(".tar") + ".json")).read_text()) for chunk in chunks]
    header = {
        "config": recorded["config"],
        "frame": "z_up",
        "image_size_px": config.render.resolution_px,
        "nsides": list(config.nsides),
        "views_per_object": len(config.view_indices),
    }
    return write_manifest(out_dir, header, sidecars)


def write_manifest(out_dir: Path, header: dict[str, Any], sidecars: list[dict[str, Any]]) -> dict[str, Any]:
    """``manifest.json`` from a header (config, frame, image size, nsides) and the shards' sidecars."""
    splits: dict[str, dict[str, Any]] = {}
    for sidecar in sidecars:
        entry = splits.setdefault(sidecar["split"], {"objects": [], "samples": 0, "shards": []})
        entry["objects"] += sidecar["objects"]
        entry["samples"] += sidecar["samples"]
        entry["shards"].append(sidecar["shard"])
    for entry in splits.values():
        entry["objects"].sort()
    manifest = {
        "schema_version": schema.SCHEMA_VERSION,
        "format": "pun-lightning NUM shards",
        **header,
        "num_anchors": {str(nside): 12 * nside * nside for nside in header["nsides"]},
        "metrics": sidecars[0]["metrics"] if sidecars else [],
        "lpips_unavailable_reason": sidecars[0]["lpips_unavailable_reason"] if sidecars else None,
        "versions": sidecars[0]["versions"] if sidecars else package_versions(),
        "splits": splits,
        "shards": {
            sidecar["shard"]: {key: sidecar[key] for key in ("split", "samples", "objects", "sha256")}
            for sidecar in sidecars
        },
        "failures": [failure for sidecar in sidecars for failure in sidecar["failures"]],
    }
    _write_json(out_dir / MANIFEST_FILE, manifest)
    return manifest


def config_from_dict(data: dict[str, Any]) -> GenerateConfig:
    """Rebuild a ``GenerateConfig`` from its ``to_dict`` form."""
    data = dict(data)
    objects = ObjectsConfig(**{**data.pop("objects", {})})
    if objects.categories is not None:
        objects = dataclasses.replace(objects, categories=tuple(objects.categories))
    render = RenderSettings(**data.pop("render", {}))
    splits = SplitConfig(**data.pop("splits", {}))
    for key in ("input_views", "nsides"):
        if data.get(key) is not None:
            data[key] = tuple(data[key])
    return GenerateConfig(objects=objects, render=render, splits=splits, **data)
