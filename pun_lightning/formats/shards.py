"""The NUM dataset format on disk: shard members, shard and sidecar names, the manifest.

Defined once for the writers (``data_gen``: ``generate``, ``import-num``, ``merge``) and every reader
(``data_gen verify``, the training DataModule).

One WebDataset sample per (object, input view). Members of a sample, by key (the part after the
sample's base name; WebDataset decodes by the last extension):

=========================  =========================================================================
key                        content
=========================  =========================================================================
``input.png``              the input image, RGB on white, 8-bit sRGB
``umap.<m>.n<k>.npy``      the UMap of metric ``m`` (psnr, ssim, mse, lpips) for HEALPix nside ``k``:
                           float32 (12·k²,), entry ``a`` = anchor ``a`` of this view, raw values
``pose.npy``               float64 (4, 4) camera-to-world pose of the input view (OpenGL convention)
``intrinsics.npy``         float64 (3, 3) pinhole K in pixels of ``input.png``
``meta.json``              ``view_index``, ``category``, ``instance_id``, ``source``, ``frame``,
                           ``radius_m``
``complexity.n<k>.npy``    optional: float64 (6, 12·k²), the view complexity of each anchor's true
                           render, rows in ``COMPLEXITY_MEASURES`` order (the official NUM release's
                           ``*_complexity.json``; docs/num_dataset.md). A sample without it is complete.
=========================  =========================================================================

``frame`` says which world axis is the object's up: ``z_up`` (this project's renders) or ``y_up``
(the official NUM release, which kept ShapeNet's raw frame). Shards are named
``<split>-<chunk:06d>.tar`` with a sidecar ``<split>-<chunk:06d>.json`` (objects, sample count,
failures, SHA-256 of the tar). A dataset folder also holds ``generation.json`` (the config it was made
with) and, once every shard is done, ``manifest.json``: the header (config, frame, image size,
nsides, views per object, metrics), per split its objects, sample count and shards, per shard its
split, sample count, objects and SHA-256, and the failures.
"""

from __future__ import annotations

import hashlib
import io
import json
import re
import tarfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

IMAGE_KEY = "input.png"
POSE_KEY = "pose.npy"
INTRINSICS_KEY = "intrinsics.npy"
META_KEY = "meta.json"
FRAMES = ("z_up", "y_up")
SPLITS = ("train", "val", "test", "heldout")
SCHEMA_VERSION = 1
GENERATION_FILE = "generation.json"
MANIFEST_FILE = "manifest.json"

#: The rows of a ``complexity`` member: the official release's names and order.
COMPLEXITY_MEASURES = (
    "normal_roughness",
    "depth_grad_var",
    "edge_density",
    "color_grad",
    "color_entropy",
    "laplacian_energy",
)

_UMAP_KEY = re.compile(r"^umap\.(?P<metric>[a-z]+)\.n(?P<nside>\d+)\.npy$")


def umap_key(metric: str, nside: int) -> str:
    """The member key of a UMap: ``umap.<metric>.n<nside>.npy``."""
    return f"umap.{metric}.n{nside}.npy"


def complexity_key(nside: int) -> str:
    """The member key of the optional per-anchor complexity: ``complexity.n<nside>.npy``."""
    return f"complexity.n{nside}.npy"


def parse_umap_key(key: str) -> tuple[str, int] | None:
    """``(metric, nside)`` of a UMap member key, or None for other keys."""
    match = _UMAP_KEY.match(key)
    return (match["metric"], int(match["nside"])) if match else None


def object_key(category: str, instance_id: str) -> str:
    """The part of a sample key that names its object: ``<category>__<instance_id>`` (the id with
    other characters than letters, digits, ``_`` and ``-`` replaced, plus a hash of it to stay unique)."""
    safe = re.sub(r"[^A-Za-z0-9_-]", "-", instance_id)
    if safe != instance_id:  # keep sanitised ids unique
        safe += "-" + hashlib.sha1(instance_id.encode()).hexdigest()[:8]
    return f"{category}__{safe}"


def sample_key(category: str, instance_id: str, view_index: int) -> str:
    """A WebDataset base name (no dots or slashes) unique per (category, instance, view):
    ``<object_key>__v<view:03d>``."""
    return f"{object_key(category, instance_id)}__v{view_index:03d}"


def object_of_sample_key(key: str) -> str:
    """The ``object_key`` part of a ``sample_key``."""
    return key.rsplit("__v", 1)[0]


def shard_name(split: str, chunk: int) -> str:
    """``<split>-<chunk:06d>.tar``."""
    if split not in SPLITS:
        raise ValueError(f"unknown split {split!r}; expected one of {SPLITS}")
    return f"{split}-{chunk:06d}.tar"


def sidecar_name(shard: str) -> str:
    """The sidecar of a shard: ``<split>-<chunk:06d>.json``."""
    return shard.removesuffix(".tar") + ".json"


class DatasetError(ValueError):
    """A dataset that cannot serve what is asked of it; the message names the file and what to change."""


def tar_samples(path: str | Path) -> Iterator[tuple[str, dict[str, bytes]]]:
    """(base name, {member key: bytes}) per sample of a shard, in order (a sample's members are
    consecutive, as WebDataset writes them); a cut or corrupt tar is a ``DatasetError`` naming it."""
    try:
        with tarfile.open(path) as archive:
            current, members = None, {}
            for member in archive:
                if not member.isfile():
                    continue
                base, _, key = member.name.partition(".")
                if base != current and current is not None:
                    yield current, members
                    members = {}
                current = base
                members[key] = archive.extractfile(member).read()
            if current is not None:
                yield current, members
    except (tarfile.TarError, EOFError, OSError) as error:
        raise DatasetError(f"{path}: unreadable tar ({error})") from error


def read_manifest(root: str | Path) -> dict[str, Any]:
    """The dataset's manifest, or a ``DatasetError`` naming the missing file and how to make it."""
    path = Path(root) / MANIFEST_FILE
    if not path.is_file():
        raise DatasetError(
            f"{path}: no manifest; generate the dataset (python -m data_gen generate --config ...) "
            "or point data.root at a folder made by data_gen"
        )
    try:
        manifest = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise DatasetError(f"{path}: not valid JSON ({error}); rewrite it with python -m data_gen merge "
                           f"{path.parent}") from error  # fmt: skip
    missing = [key for key in ("metrics", "nsides", "splits", "shards") if key not in manifest]
    if not isinstance(manifest, dict) or missing:
        raise DatasetError(f"{path}: not a NUM manifest (missing {missing or 'everything'}); rewrite it with "
                           f"python -m data_gen merge {path.parent}")  # fmt: skip
    return manifest


def file_sha256(path: str | Path) -> str:
    """The SHA-256 of a file, read in 1 MiB blocks (what sidecars and the manifest record per shard)."""
    digest = hashlib.sha256()
    with open(path, "rb") as stream:
        for block in iter(lambda: stream.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def encode_png(image: np.ndarray) -> bytes:
    """(H, W, 3) float in [0, 1] (or uint8) → the bytes of an 8-bit RGB PNG member."""
    if image.dtype != np.uint8:
        image = np.round(np.clip(image, 0.0, 1.0) * 255).astype(np.uint8)
    buffer = io.BytesIO()
    Image.fromarray(image).save(buffer, format="PNG")
    return buffer.getvalue()


def encode_npy(array: np.ndarray) -> bytes:
    """An array → the bytes of an ``.npy`` member (no pickles)."""
    buffer = io.BytesIO()
    np.save(buffer, np.asarray(array), allow_pickle=False)
    return buffer.getvalue()


def decode_npy(data: bytes) -> np.ndarray:
    """The bytes of an ``.npy`` member → the array."""
    return np.load(io.BytesIO(data), allow_pickle=False)


#: What every reader says of a shard that no longer matches its manifest entry.
SHARD_CHANGED = "the shard was cut or replaced after it was written; python -m data_gen verify checks the whole dataset"


def check_shard(path: Path, entry: dict[str, Any], where: Path, full: bool = True) -> None:
    """``DatasetError`` unless the shard at ``path`` has the size and (``full``) the SHA-256 that its
    entry in the manifest ``where`` records: every reader of shards checks them before it reads one."""
    if not path.is_file():
        raise DatasetError(f"{path}: listed in {where} but missing")
    size = path.stat().st_size
    if "bytes" in entry and size != entry["bytes"]:
        raise DatasetError(f"{path}: {size} bytes, {where} says {entry['bytes']}: {SHARD_CHANGED}")
    if full:
        digest = file_sha256(path)
        if digest != entry["sha256"]:
            raise DatasetError(f"{path}: SHA-256 {digest[:12]}… differs from {where}'s {entry['sha256'][:12]}…: "
                               f"{SHARD_CHANGED}")  # fmt: skip
    elif "bytes" not in entry:
        raise DatasetError(f"{where}: no shard sizes (a dataset written before they were recorded), so "
                           "data.check=size cannot check it; use data.check=full")  # fmt: skip


#: The value types a UMap member may hold (written as float32; float64 is read as well, losslessly).
UMAP_DTYPES = (np.float32, np.float64)


def decode_umap(data: bytes, where: str, key: str, length: int) -> np.ndarray:
    """The bytes of a UMap member → (length,) float32, or ``DatasetError`` naming ``where`` (the shard and
    sample) and ``key``: not an ``.npy``, another value type (integers, float16, booleans, strings), another
    shape, or a non-finite value."""
    try:
        values = decode_npy(data)
    except (ValueError, OSError, EOFError) as error:
        raise DatasetError(f"{where}: key {key!r} is not a readable .npy array ({error})") from None
    if values.dtype.type not in UMAP_DTYPES:
        raise DatasetError(f"{where}: key {key!r} holds {values.dtype} values; a UMap holds float32 "
                           "(python -m data_gen verify names every bad sample)")  # fmt: skip
    if values.shape != (length,):
        raise DatasetError(f"{where}: key {key!r} has shape {values.shape}, expected ({length},)")
    bad = int(np.sum(~np.isfinite(values)))
    if bad:
        raise DatasetError(f"{where}: key {key!r} has {bad} non-finite values; the dataset is damaged "
                           "(python -m data_gen verify names every bad sample)")  # fmt: skip
    return values.astype(np.float32, copy=False)
