"""``python -m data_gen import-num``: the official NUM release as this project's shards.

Layout read (PROTOCOL §2): ``<src>/<synset>/<instance>/images/viewpoint_{i}_offset_phi_0.png``
(64×64 RGB on white) and ``<src>/<synset>/<instance>/uncertainties/viewpoint_{i}_offset_phi_0.json``
(``PSNR``, ``SSIM``, ``MSE``, ``LPIPS``: 48 floats each, entry k = anchor k of view i), i = 0..47,
and, where the release has one, ``viewpoint_{i}_offset_phi_0_complexity.json``: the same four lists
and ``complexity``, six lists of 48 floats (``shards.COMPLEXITY_MEASURES``), imported exactly
(float64) as the sample's ``complexity.n2.npy``; its four lists must equal the view's.
Values are kept as given (LPIPS included). Input view i sits at canonical nside-2 anchor i at radius
2.732; the official renders kept ShapeNet's raw Y-up frame, so every sample records ``frame: y_up``.
Missing or bad files are reported by path in the manifest's ``failures`` (the view is skipped),
and the command exits non-zero.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

from data_gen.objects.sources import SHAPENET_SYNSETS
from data_gen.shards import ShardWriter, claim_folder, hold_folder, record_folder, write_manifest
from data_gen.splits import SplitConfig, assign_splits, unit_hash
from pun_lightning.formats import shards
from pun_lightning.geometry import DEFAULT_FOV_DEG, DEFAULT_RADIUS_M, canonical_anchors, intrinsics, look_at_directions
from pun_lightning.views import image_pixels

OFFICIAL_METRICS = {"psnr": "PSNR", "ssim": "SSIM", "mse": "MSE", "lpips": "LPIPS"}
OFFICIAL_VIEWS = 48
OFFICIAL_SIZE_PX = 64


def _official_sample(instance_dir: Path, category: str, view: int, poses: np.ndarray) -> dict[str, Any]:
    """One sample, or a ValueError/FileNotFoundError naming the bad file and key."""
    image_path = instance_dir / "images" / f"viewpoint_{view}_offset_phi_0.png"
    umap_path = instance_dir / "uncertainties" / f"viewpoint_{view}_offset_phi_0.json"
    for path in (image_path, umap_path):
        if not path.is_file():
            raise FileNotFoundError(f"{path}: missing")
    try:
        image = Image.open(image_path)
        image.load()
    except (OSError, Image.DecompressionBombError) as error:  # a header claiming a huge image: one bad view
        raise ValueError(f"{image_path}: unreadable image ({error})") from error
    if image.mode != "RGBA":  # by its mode and bit depth: 16-bit grey scaled, not clipped to white
        pixels = image_pixels(image)
        image = Image.fromarray(pixels, "RGBA" if pixels.shape[-1] == 4 else "RGB")
    if image.mode == "RGBA":  # alpha-0 pixels to white, as the reference does
        white = Image.new("RGBA", image.size, (255, 255, 255, 255))
        image = Image.alpha_composite(white, image)
    image = image.convert("RGB")
    if image.size != (OFFICIAL_SIZE_PX, OFFICIAL_SIZE_PX):
        raise ValueError(f"{image_path}: size {image.size}, expected {OFFICIAL_SIZE_PX}×{OFFICIAL_SIZE_PX}")
    try:
        values = json.loads(umap_path.read_text())
    except json.JSONDecodeError as error:
        raise ValueError(f"{umap_path}: not valid JSON ({error})") from error
    meta = {"view_index": view, "category": category, "instance_id": instance_dir.name, "source": "num_official",
            "frame": "y_up", "radius_m": DEFAULT_RADIUS_M}  # fmt: skip
    sample = {
        "__key__": shards.sample_key(category, instance_dir.name, view),
        shards.IMAGE_KEY: shards.encode_png(np.asarray(image)),
        shards.POSE_KEY: shards.encode_npy(poses[view]),
        shards.INTRINSICS_KEY: shards.encode_npy(intrinsics(DEFAULT_FOV_DEG, OFFICIAL_SIZE_PX)),
        shards.META_KEY: json.dumps(meta).encode(),
    }
    if not isinstance(values, dict):
        raise ValueError(f"{umap_path}: expected an object with keys {list(OFFICIAL_METRICS.values())}, got "
                         f"{type(values).__name__}")  # fmt: skip
    for metric, official in OFFICIAL_METRICS.items():
        if official not in values:
            raise ValueError(f"{umap_path}: key {official!r} is missing (keys: {sorted(values)})")
        try:
            umap = np.asarray(values[official], dtype=np.float32)
        except (TypeError, ValueError) as error:  # nested lists, strings, null
            raise ValueError(f"{umap_path}: key {official!r} must be {OFFICIAL_VIEWS} numbers ({error})") from error
        if umap.shape != (OFFICIAL_VIEWS,) or not np.all(np.isfinite(umap)):
            raise ValueError(
                f"{umap_path}: key {official!r} must be {OFFICIAL_VIEWS} finite numbers, got shape {umap.shape}"
            )
        sample[shards.umap_key(metric, 2)] = shards.encode_npy(umap)
    complexity_path = umap_path.with_name(umap_path.stem + "_complexity.json")
    if complexity_path.is_file():
        sample[shards.complexity_key(2)] = shards.encode_npy(_official_complexity(complexity_path, values))
    return sample


def _official_complexity(path: Path, values: dict[str, Any]) -> np.ndarray:
    """(6, 48) float64 complexity of one official view, or a ValueError naming the file and key."""
    try:
        record = json.loads(path.read_text())
    except json.JSONDecodeError as error:
        raise ValueError(f"{path}: not valid JSON ({error})") from error
    if not isinstance(record, dict) or not isinstance(record.get("complexity"), dict):
        raise ValueError(f"{path}: key 'complexity' is missing or not an object")
    for official in OFFICIAL_METRICS.values():
        if record.get(official) != values[official]:
            raise ValueError(f"{path}: key {official!r} differs from the view's uncertainties file")
    rows = []
    for measure in shards.COMPLEXITY_MEASURES:
        if measure not in record["complexity"]:
            raise ValueError(f"{path}: key 'complexity.{measure}' is missing (keys: {sorted(record['complexity'])})")
        try:
            row = np.asarray(record["complexity"][measure], dtype=np.float64)
        except (TypeError, ValueError) as error:
            raise ValueError(
                f"{path}: key 'complexity.{measure}' must be {OFFICIAL_VIEWS} numbers ({error})"
            ) from error
        if row.shape != (OFFICIAL_VIEWS,) or not np.all(np.isfinite(row)):
            raise ValueError(
                f"{path}: key 'complexity.{measure}' must be {OFFICIAL_VIEWS} finite numbers, got shape {row.shape}"
            )
        rows.append(row)
    return np.stack(rows)


def import_num(
    src: str | Path,
    out: str | Path,
    splits: SplitConfig | None = None,
    objects_per_shard: int = 8,
    overwrite: bool = False,
) -> dict[str, Any]:
    """Convert an official NUM folder; returns the manifest (its ``failures`` list what was skipped).

    ``out`` must be empty or hold this same import (``data_gen.shards.claim_folder``); ``overwrite``
    removes the dataset files there (shards, sidecars, records: nothing else) once this run holds the
    folder, and never while another run writes it (``data_gen.shards.hold_folder``).
    """
    src, out = Path(src), Path(out)
    splits = splits or SplitConfig()
    if not (isinstance(objects_per_shard, int) and objects_per_shard >= 1):
        raise ValueError(f"import-num: --objects_per_shard must be a positive object count, got {objects_per_shard}")
    if not src.is_dir():
        raise FileNotFoundError(f"import-num: --src {src} is not a folder")
    instances = sorted(p for p in src.glob("*/*") if p.is_dir() and (p / "uncertainties").is_dir())
    seen: dict[Path, Path] = {}
    for instance in instances:  # a symbolic link to another instance would import it twice
        first = seen.setdefault(instance.resolve(), instance)
        if first != instance:
            raise ValueError(f"import-num: {instance} and {first} are the same folder (a symbolic link); "
                             "remove one of them from --src")  # fmt: skip
    if not instances:
        raise FileNotFoundError(f"import-num: {src} has no <synset>/<instance>/uncertainties folders")
    settings = {"src": str(src), "splits": json.loads(json.dumps(splits.__dict__, default=list)),
                "objects_per_shard": objects_per_shard}  # fmt: skip
    record = claim_folder(out, "import-num", settings, overwrite)
    with hold_folder(out, record, overwrite=overwrite):
        return _import(src, out, splits, objects_per_shard, instances, settings, record)


def _import(src: Path, out: Path, splits: SplitConfig, objects_per_shard: int, instances: list[Path],
            settings: dict[str, Any], record: dict[str, Any]) -> dict[str, Any]:  # fmt: skip
    """``import_num`` once the folder is held."""
    record_folder(out, record)
    poses = look_at_directions(canonical_anchors(2), DEFAULT_RADIUS_M)
    by_split: dict[str, list[tuple[str, Path]]] = {split: [] for split in shards.SPLITS}
    categorised = [(SHAPENET_SYNSETS.get(path.parent.name, path.parent.name), path) for path in instances]
    assignment = assign_splits([(category, path.name) for category, path in categorised], splits)
    for category, instance_dir in categorised:
        by_split[assignment[category, instance_dir.name]].append((category, instance_dir))
    sidecars = []
    for split, members in by_split.items():
        members.sort(key=lambda item: unit_hash(splits.seed, "order", f"{item[0]}/{item[1].name}"))
        for start in range(0, len(members), objects_per_shard):
            writer = ShardWriter(out, split, start // objects_per_shard)
            try:
                for category, instance_dir in members[start : start + objects_per_shard]:
                    written = 0
                    for view in range(OFFICIAL_VIEWS):
                        try:
                            writer.write(_official_sample(instance_dir, category, view, poses))
                            written += 1
                        except (OSError, ValueError, TypeError) as error:
                            writer.add_failure(f"{category}/{instance_dir.name}", str(error))
                    if written:
                        writer.add_object(f"{category}/{instance_dir.name}")
            except BaseException:
                writer.abort()
                raise
            sidecars.append(writer.finish(metrics=list(OFFICIAL_METRICS), lpips_unavailable_reason=None))
    header = {
        "config": {"import_num": settings},
        "frame": "y_up",
        "image_size_px": OFFICIAL_SIZE_PX,
        "nsides": [2],
        "views_per_object": OFFICIAL_VIEWS,
    }
    return write_manifest(out, header, sidecars)
