"""``python -m data_gen verify <dir>``: decode every sample and check it against the manifest.

Checks: the manifest reads (``read_manifest``); every shard in the manifest exists with its SHA-256
and sample count; each sample decodes (a truncated or corrupt tar is reported with the shard); the
image is (S, S, 3) at the manifest's size; every UMap listed by the manifest is present, has
12·nside² finite values within the metric's range; the pose is a rigid 4×4 matrix; the metadata
names the sample's category and instance, one of the objects the manifest lists for its shard; an
optional ``complexity`` member has (6, 12·nside²) finite values for a nside of the manifest; no
sample key occurs twice. The first problem raises
``VerificationError`` naming the shard, the sample and the key. ``generate`` runs it before it
reports success.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
from PIL import Image

from pun_lightning.formats import shards
from pun_lightning.formats.shards import decode_npy

#: Plausible ranges of raw metric values (PSNR capped at 100 dB for identical images).
METRIC_RANGES: dict[str, tuple[float, float]] = {
    "psnr": (0.0, 100.0),
    "ssim": (-1.0, 1.0),
    "mse": (0.0, 1.0),
    "lpips": (0.0, 2.0),
}


class VerificationError(RuntimeError):
    """A dataset problem; the message names the file, sample and key."""


def _samples(path: Path):
    """``shards.tar_samples``, a bad tar raising VerificationError."""
    try:
        yield from shards.tar_samples(path)
    except shards.DatasetError as error:
        raise VerificationError(str(error)) from error


def verify(out_dir: str | Path) -> str:
    """Check a dataset folder; returns a one-line summary or raises ``VerificationError``."""
    out_dir = Path(out_dir)
    manifest_path = out_dir / shards.MANIFEST_FILE
    if not manifest_path.is_file():
        raise VerificationError(f"{manifest_path}: missing (run `python -m data_gen merge {out_dir}` after generation)")
    try:
        manifest = shards.read_manifest(out_dir)
    except shards.DatasetError as error:
        raise VerificationError(str(error)) from error
    size = manifest["image_size_px"]
    metrics, nsides = manifest["metrics"], manifest["nsides"]
    total, seen, with_complexity = 0, {}, 0
    for shard, entry in sorted(manifest["shards"].items()):
        path = out_dir / shard
        try:
            shards.check_shard(path, entry, out_dir / shards.MANIFEST_FILE)
        except shards.DatasetError as error:
            raise VerificationError(str(error)) from None
        count = 0
        listed = {shards.object_key(*name.split("/", 1)) for name in entry.get("objects", [])}
        for key, members in _samples(path):
            if key in seen:
                raise VerificationError(f"{path}: sample key {key!r} also in {seen[key]} (two samples with one key)")
            seen[key] = path
            if "objects" in entry and shards.object_of_sample_key(key) not in listed:
                raise VerificationError(f"{path}: sample {key!r} is of none of the {len(entry['objects'])} objects "
                                        "the manifest lists for this shard")  # fmt: skip
            _check_sample(path, key, members, size, metrics, nsides, manifest.get("frame"))
            with_complexity += _check_complexity(f"{path} sample {key}", members, nsides)
            count += 1
        if count != entry["samples"]:
            raise VerificationError(f"{path}: {count} samples, the manifest says {entry['samples']}")
        total += count
    expected = sum(split["samples"] for split in manifest["splits"].values())
    if total != expected:
        raise VerificationError(f"{out_dir}: {total} samples in shards, the manifest's splits say {expected}")
    complexity = f"; view complexity on {with_complexity}" if with_complexity else ""
    return (
        f"{total} samples in {len(manifest['shards'])} shards verified (metrics {', '.join(metrics)}; nside {nsides}"
        f"{complexity})"
    )


def _check_complexity(where: str, members: dict[str, bytes], nsides) -> int:
    """1 when the sample has a well-formed complexity member, 0 without one; VerificationError otherwise."""
    found = [key for key in members if key.startswith("complexity.")]
    if not found:
        return 0
    expected = {shards.complexity_key(nside): nside for nside in nsides}
    for key in found:
        if key not in expected:
            raise VerificationError(f"{where}: key {key!r} is for none of the manifest's nsides {list(nsides)}")
        values = decode_npy(members[key])
        shape = (len(shards.COMPLEXITY_MEASURES), 12 * expected[key] ** 2)
        if values.shape != shape:
            raise VerificationError(f"{where}: key {key!r} has shape {values.shape}, expected {shape}")
        if not np.all(np.isfinite(values)):
            raise VerificationError(f"{where}: key {key!r} has {int(np.sum(~np.isfinite(values)))} non-finite values")
    return 1


def _check_sample(path: Path, key: str, members: dict[str, bytes], size: int, metrics, nsides, frame) -> None:
    where = f"{path} sample {key}"
    for required in (shards.IMAGE_KEY, shards.POSE_KEY, shards.INTRINSICS_KEY, shards.META_KEY):
        if required not in members:
            raise VerificationError(f"{where}: key {required!r} is missing (present: {sorted(members)})")
    try:
        image = np.asarray(Image.open(io.BytesIO(members[shards.IMAGE_KEY])))
    except OSError as error:
        raise VerificationError(f"{where}: key {shards.IMAGE_KEY!r} is not a readable PNG ({error})") from error
    if image.shape != (size, size, 3):
        raise VerificationError(
            f"{where}: key {shards.IMAGE_KEY!r} has shape {image.shape}, expected {(size, size, 3)}"
        )
    pose = decode_npy(members[shards.POSE_KEY])
    if pose.shape != (4, 4) or not np.allclose(pose[:3, :3] @ pose[:3, :3].T, np.eye(3), atol=1e-4):
        raise VerificationError(f"{where}: key {shards.POSE_KEY!r} is not a rigid 4×4 pose")
    try:
        meta = json.loads(members[shards.META_KEY])
        named = shards.sample_key(meta["category"], meta["instance_id"], int(meta["view_index"]))
    except (ValueError, KeyError, TypeError) as error:
        raise VerificationError(f"{where}: key {shards.META_KEY!r} does not name the sample's category, "
                                f"instance_id and view_index ({type(error).__name__}: {error})") from error  # fmt: skip
    if named != key:
        raise VerificationError(f"{where}: key {shards.META_KEY!r} names sample {named!r}, not this one")
    if frame is not None and meta.get("frame") != frame:
        raise VerificationError(
            f"{where}: key {shards.META_KEY!r} frame {meta.get('frame')!r}, manifest says {frame!r}"
        )
    for metric in metrics:
        low, high = METRIC_RANGES[metric]
        for nside in nsides:
            umap_key = shards.umap_key(metric, nside)
            if umap_key not in members:
                raise VerificationError(f"{where}: key {umap_key!r} is missing")
            try:
                values = shards.decode_umap(members[umap_key], where, umap_key, 12 * nside * nside)
            except shards.DatasetError as error:
                raise VerificationError(str(error)) from None
            if values.min() < low or values.max() > high:
                found = f"[{values.min():.4g}, {values.max():.4g}]"
                raise VerificationError(f"{where}: key {umap_key!r} has values in {found}, outside [{low}, {high}]")
