"""NUM dataset generation: objects → renders → UMap labels → WebDataset shards.

For each object and each input view (the canonical nside-2 anchors, PROTOCOL §1): render the input,
render its anchor views for every configured nside, and label them (``data_gen.labels``: synthesise
the anchors from the input view alone and compare, PSNR, SSIM, MSE, LPIPS). One sample per
(object, view), in the format of ``pun_lightning.formats.shards``.

The pieces, by role: ``config`` (what to make), ``plan`` (which objects go into which shard),
``shards`` (the writer: temporary name, sidecar, rename; the manifest; ``merge``) and, here, the
per-object work (``ObjectProcessor``) and the runs over the plan: ``--shard-index i --num-shards n``
(a cluster job array) takes every n-th chunk with no coordination, and ``--workers N`` runs chunks in
N local processes, one Blender each. A chunk whose shard and sidecar exist is done and skipped on a
re-run, so a killed run resumes with the same samples and no truncated tar. When every chunk of the
plan is done, ``manifest.json`` is written.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import multiprocessing
import os
import queue
import signal
import sys
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import torch

from data_gen.complexity_measures import anchor_complexity
from data_gen.config import GenerateConfig, load_class
from data_gen.labels import UMapLabeler
from data_gen.objects.sources import ObjectLoadError, ObjectRef
from data_gen.plan import Chunk, plan_chunks
from data_gen.shards import (
    ShardWriter,
    chunk_done,
    claim_folder,
    generation_record,
    hold_folder,
    merge,
    record_folder,
    stale_shard,
)
from data_gen.synthesize import Synthesizer
from data_gen.verify import VerificationError, verify
from pun_lightning.formats import shards
from pun_lightning.geometry import canonical_anchors, look_at_directions, view_anchors
from pun_lightning.metrics import ImageMetrics
from pun_lightning.timing import Stopwatch
from pun_lightning.views import Views

INPUT_SEED, GROUND_TRUTH_SEED = 0, 1  # Cycles seeds of input renders and of anchor ground truth


class ObjectProcessor:
    """Renders and labels the samples of one object at a time; holds one Blender and one labeler.

    The work of an object, step by step: ``render_inputs`` (the input views), then per input view
    ``truth_at_anchors`` (ground truth at its anchors, per nside) and ``label`` (its UMaps), and
    ``sample`` (the shard members). ``stopwatch`` adds up the seconds of each phase (render,
    synthesis, metrics, complexity, writing).
    """

    def __init__(self, config: GenerateConfig):
        from data_gen.render import BlenderRenderer  # bpy only where rendering happens

        self.config = config
        self.renderer = BlenderRenderer(config.render)
        self.stopwatch = Stopwatch("render", "synthesis", "metrics", "complexity", "writing")
        synthesizer = load_class(config.synthesizer, Synthesizer)(**config.synthesizer_args)
        self.labeler = UMapLabeler(synthesizer, ImageMetrics(config.lpips_weights), self.stopwatch)
        directions = canonical_anchors(2)[list(config.view_indices)]
        self.input_poses = look_at_directions(directions, config.radius_m)
        self.anchor_poses = {
            nside: look_at_directions(view_anchors(directions, nside), config.radius_m) for nside in config.nsides
        }  # (V, K, 4, 4) per nside

    @property
    def timings(self) -> dict[str, float]:
        return self.stopwatch.seconds

    def render_inputs(self, ref: ObjectRef) -> Views:
        """Load the object (``ObjectLoadError`` for a broken one) and render its input views."""
        with self.stopwatch("render"):
            self.renderer.load(ref)
            return self.renderer.render(self.input_poses, seed=INPUT_SEED)

    def truth_at_anchors(self, position: int, nside: int) -> Views:
        """Ground truth at the anchors of input view ``position``, rendered with another sampling seed
        than the input, so that every anchor, anchor 0 (the input pose) included, compares against an
        independent render."""
        with self.stopwatch("render"):
            return self.renderer.render(self.anchor_poses[nside][position], seed=GROUND_TRUTH_SEED)

    def label(self, view: Views, position: int) -> dict[str, np.ndarray]:
        """The shard members of every UMap of one input view (all metrics, every nside)."""
        members = {}
        for nside in self.config.nsides:
            truth = self.truth_at_anchors(position, nside)
            values = self.labeler(view, truth)
            if self.config.complexity:
                with self.stopwatch("complexity"):
                    members[shards.complexity_key(nside)] = shards.encode_npy(anchor_complexity(truth))
            with self.stopwatch("writing"):
                for metric, umap in values.items():
                    members[shards.umap_key(metric, nside)] = shards.encode_npy(umap.numpy().astype(np.float32))
        return members

    def sample(self, ref: ObjectRef, view: Views, view_index: int) -> dict[str, Any]:
        """The image, pose, intrinsics and metadata members of one input view."""
        meta = {
            "view_index": view_index,
            "category": ref.category,
            "instance_id": ref.instance_id,
            "source": ref.source,
            "frame": "z_up",
            "radius_m": self.config.radius_m,
        }
        with self.stopwatch("writing"):
            return {
                "__key__": shards.sample_key(ref.category, ref.instance_id, view_index),
                shards.IMAGE_KEY: shards.encode_png(view.image[0]),  # upnet_image of the render
                shards.POSE_KEY: shards.encode_npy(view.c2w[0]),
                shards.INTRINSICS_KEY: shards.encode_npy(view.intrinsics),
                shards.META_KEY: json.dumps(meta).encode(),
            }

    def samples(self, ref: ObjectRef) -> Iterator[dict[str, Any]]:
        """The object's samples, one per input view (raises ``ObjectLoadError`` for a broken object)."""
        inputs = self.render_inputs(ref)
        for position, view_index in enumerate(self.config.view_indices):
            view = inputs[position]
            yield {**self.sample(ref, view, view_index), **self.label(view, position)}

    def write_chunk(self, chunk: Chunk, out_dir: Path, on_object=None) -> dict[str, Any]:
        """Write one shard (``data_gen.shards.ShardWriter``); returns its sidecar.

        ``on_object(failed: bool)`` is called after each object (progress reporting)."""
        writer = ShardWriter(out_dir, chunk.split, chunk.index)
        for ref in chunk.refs:
            try:
                samples = list(self.samples(ref))
            except ObjectLoadError as error:
                writer.add_failure(ref.name, str(error))
                if on_object is not None:
                    on_object(True)
                continue
            with self.stopwatch("writing"):
                for sample in samples:
                    writer.write(sample)
            writer.add_object(ref.name)
            if on_object is not None:
                on_object(False)
        metrics = self.labeler.metrics
        return writer.finish(metrics=list(metrics.available), lpips_unavailable_reason=metrics.lpips_unavailable_reason)

    def close(self) -> None:
        self.renderer.close()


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
def _spawn_environment() -> Iterator[None]:
    """The process state that spawned generation workers start from, set only while they are spawned.

    - ``OMP_WAIT_POLICY=PASSIVE`` (unless set): torch's OpenMP threads otherwise spin-wait after each
      op and steal the cores Cycles renders on (3× slower generation, measured); it must be in the
      environment before a worker loads torch.
    - ``sys.path`` without the folders that importing bpy adds: children start with the parent's
      sys.path, and with Blender's ``scripts/modules`` on it ``import bpy`` finds Blender's pure-Python
      ``bpy`` package before the bpy module itself.
    """
    saved_path, saved_policy = list(sys.path), os.environ.get("OMP_WAIT_POLICY")
    sys.path[:] = [entry for entry in saved_path if f"{os.sep}bpy{os.sep}" not in entry]
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    try:
        yield
    finally:
        sys.path[:] = saved_path
        if saved_policy is None:
            os.environ.pop("OMP_WAIT_POLICY", None)


def generate(
    config: GenerateConfig,
    workers: int = 1,
    shard_index: int = 0,
    num_shards: int = 1,
    progress: bool = True,
    overwrite: bool = False,
) -> dict[str, Any] | None:
    """Generate (or resume) this part of the dataset; returns the manifest once every chunk is done.

    On a rerun, every finished shard of this part is compared with its sidecar (size, SHA-256) and
    written again if it changed. Once the manifest is written, the whole dataset goes through
    ``data_gen.verify`` (decode, ranges, duplicate keys), which raises ``VerificationError`` rather than
    reporting success.

    The folder must be empty or hold this config's data (``data_gen.shards.claim_folder``; with
    ``overwrite`` its dataset files are removed once this run holds the folder, never while another
    run writes it: ``hold_folder``). The config is recorded in ``generation.json``
    once the first object is done, so a run that fails to start (a missing GPU, a synthesizer that
    does not import, an empty object source) leaves the folder as it was.

    Args:
        workers: local processes, each with its own Blender.
        shard_index, num_shards: this job's part of the plan (chunk ``c`` belongs to part ``c % num_shards``).
    """
    if not 0 <= shard_index < num_shards:
        raise ValueError(f"--shard-index must be in 0..{num_shards - 1}, got {shard_index}")
    if workers < 1:
        raise ValueError(f"--workers must be at least 1, got {workers}")
    out_dir = Path(config.out_dir)
    record = claim_folder(out_dir, "generate", generation_record(config), overwrite)
    load_class(config.synthesizer, Synthesizer)  # a bad synthesizer fails here, before anything is written
    if config.lpips_weights is not None and not Path(config.lpips_weights).is_file():  # and missing weights
        raise ValueError(f"lpips_weights: {config.lpips_weights} is not a file (a local LPIPS-VGG weights file; "
                         "null leaves LPIPS out)")  # fmt: skip
    chunks = plan_chunks(config)
    if not chunks:
        raise ValueError("the object source lists no objects")
    with hold_folder(out_dir, record, shard_index, num_shards, overwrite):
        return _generate(config, out_dir, record, chunks, workers, shard_index, num_shards, progress)


def _generate(config: GenerateConfig, out_dir: Path, record: dict[str, Any], chunks: list[Chunk], workers: int,
              shard_index: int, num_shards: int, progress: bool) -> dict[str, Any] | None:  # fmt: skip
    """``generate`` once the folder is held: this part's chunks, then the manifest when every part is done."""
    mine = [chunk for position, chunk in enumerate(chunks) if position % num_shards == shard_index]
    _redo_stale_shards([chunk for chunk in mine if chunk_done(chunk, out_dir)], out_dir)
    todo = [chunk for chunk in mine if not chunk_done(chunk, out_dir)]
    total_objects = sum(len(chunk.refs) for chunk in todo)

    from tqdm import tqdm

    bar = tqdm(total=total_objects, unit="obj", desc=f"part {shard_index + 1}/{num_shards}", disable=not progress)
    failed = 0

    def on_object(object_failed: bool) -> None:
        nonlocal failed
        record_folder(out_dir, record)  # an object is done: renderer, synthesizer and metrics work
        failed += object_failed
        bar.update(1)
        bar.set_postfix(failed=failed, refresh=False)
        interrupted.check()

    interrupted = _Interrupt()
    if workers == 1 or len(todo) <= 1:
        processor = ObjectProcessor(config)
        try:
            with interrupted.caught():  # after the renderer exists: Blender's own handler is replaced
                for chunk in todo:
                    processor.write_chunk(chunk, out_dir, on_object)
        finally:
            processor.close()
    else:
        threads = max(1, (os.cpu_count() or 1) // workers)
        context = multiprocessing.get_context("spawn")  # one fresh Blender per process
        events = context.Queue()
        with _spawn_environment():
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
    if not todo:
        record_folder(out_dir, record)
    if not all(chunk_done(chunk, out_dir) for chunk in chunks):
        return None
    manifest = merge(out_dir)
    try:
        verify(out_dir)  # never report success for a dataset that `verify` rejects
    except VerificationError as error:
        raise VerificationError(f"generate wrote a dataset that fails verification: {error}") from error
    return manifest


class _Interrupt:
    """Ctrl-C for an in-process generation. Cycles swallows a ``KeyboardInterrupt`` raised while it
    renders (the run went on, and ended with exit 0, 3 times in 4), so SIGINT only sets a flag here and
    ``check`` raises the interrupt between objects: the chunk being written is left as its temporary
    file, the finished shards stay, and the same command resumes."""

    def __init__(self) -> None:
        self.received = False

    @contextlib.contextmanager
    def caught(self) -> Iterator[None]:
        if threading.current_thread() is not threading.main_thread():  # signals reach the main thread only
            yield
            return
        previous = signal.signal(signal.SIGINT, self._handle)
        try:
            yield
        finally:
            signal.signal(signal.SIGINT, previous)

    def _handle(self, signum, frame) -> None:
        if self.received:  # a second Ctrl-C: stop now, wherever it lands
            raise KeyboardInterrupt("generate: interrupted twice")
        self.received = True
        print("generate: interrupted; stopping after the object being made (Ctrl-C again to stop now)",
              file=sys.stderr, flush=True)  # fmt: skip

    def check(self) -> None:
        if self.received:
            raise KeyboardInterrupt("generate: interrupted between objects")


def _redo_stale_shards(done: list[Chunk], out_dir: Path) -> None:
    """A finished shard that changed after it was written (cut, edited, replaced) is written again:
    generation is deterministic, so the redone shard is the one that was there. Its shard and sidecar
    are removed (with the manifest, which listed the old checksum) and the chunk joins the work."""
    for chunk in done:
        reason = stale_shard(chunk, out_dir)
        if reason is None:
            continue
        print(f"{out_dir / chunk.name}: {reason} (changed after it was written); writing it again", file=sys.stderr)
        (out_dir / chunk.name).unlink()
        (out_dir / shards.sidecar_name(chunk.name)).unlink()
        (out_dir / shards.MANIFEST_FILE).unlink(missing_ok=True)
