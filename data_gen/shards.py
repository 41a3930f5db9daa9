"""Writing NUM shards (format: ``pun_lightning.formats.shards``): shards, sidecars, the manifest.

One writer for every producer of shards (``generate``, ``import-num``, the tests' tiny datasets).
A shard is written to ``<name>.tmp``; ``ShardWriter.finish`` checksums it, writes its sidecar
``<name>.json`` (objects, sample count, failures, SHA-256, package versions) and then renames the
shard into place, so a shard that exists is complete and a chunk whose shard and sidecar exist is
done. ``write_manifest`` combines the sidecars into ``manifest.json``; ``merge`` does so for a
generated folder once every chunk of its plan is done.

The shards are written with ``webdataset.TarWriter`` (what ``ShardWriter`` of webdataset uses
underneath) because shard boundaries follow chunks of objects, not sample counts, and each goes
through a temporary name. Every member carries the same modification time (``MEMBER_MTIME``;
webdataset's default is the time of writing), so a shard's bytes, and its SHA-256, depend on its
samples alone: the same config gives byte-identical shards on every run and machine.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import platform
import re
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import torch
import webdataset

from data_gen.config import GenerateConfig, config_from_dict
from data_gen.plan import Chunk, plan_chunks
from pun_lightning.formats import shards

MEMBER_MTIME = 946_684_800.0  # 2000-01-01T00:00:00Z: the modification time of every tar member


class ShardWriter:
    """One shard of ``split`` with chunk index ``index`` in ``out_dir``, written through a temporary name.

    ``write`` samples, ``add_object`` / ``add_failure`` as objects finish, then ``finish(**fields)``
    (extra sidecar fields: ``metrics``, ``lpips_unavailable_reason``). A writer that is never
    finished leaves only ``<name>.tmp``, which the next run overwrites.
    """

    def __init__(self, out_dir: str | Path, split: str, index: int):
        self.out_dir = Path(out_dir)
        self.split, self.index = split, index
        self.name = shards.shard_name(split, index)
        self.temporary = self.out_dir / (self.name + ".tmp")
        self.objects: list[str] = []
        self.failures: list[dict[str, str]] = []
        self.samples = 0
        self._tar = webdataset.TarWriter(str(self.temporary), mtime=MEMBER_MTIME)

    def write(self, sample: dict[str, Any]) -> None:
        self._tar.write(sample)
        self.samples += 1

    def add_object(self, name: str) -> None:
        self.objects.append(name)

    def add_failure(self, name: str, reason: str) -> None:
        self.failures.append({"object": name, "reason": reason})

    def abort(self) -> None:
        """Close and remove the temporary shard (an error stopped the writing; nothing is left behind)."""
        self._tar.close()
        self.temporary.unlink(missing_ok=True)

    def finish(self, **fields: Any) -> dict[str, Any]:
        """Close the tar, write the sidecar, rename the shard into place; returns the sidecar."""
        self._tar.close()
        sidecar = {"shard": self.name, "split": self.split, "chunk": self.index,
                   "sha256": shards.file_sha256(self.temporary), "bytes": self.temporary.stat().st_size,
                   "versions": package_versions(), "objects": self.objects, "samples": self.samples,
                   "failures": self.failures, **fields}  # fmt: skip
        write_json(self.out_dir / shards.sidecar_name(self.name), sidecar)
        self.temporary.replace(self.out_dir / self.name)
        return sidecar


def write_json(path: Path, data: Any) -> None:
    """Write JSON through a temporary name (a reader never sees half a file)."""
    temporary = path.with_name(path.name + ".tmp")
    temporary.write_text(json.dumps(data, indent=2, sort_keys=True))
    temporary.replace(path)


def package_versions() -> dict[str, str]:
    """Versions of what shaped the data (bpy only when it is already imported)."""
    import importlib.metadata

    import healpy
    import torchmetrics

    versions = {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "torch": torch.__version__,
        "torchmetrics": torchmetrics.__version__,
        "webdataset": getattr(webdataset, "__version__", "unknown"),
        "healpy": healpy.__version__,
        "pun_lightning": importlib.metadata.version("pun-lightning"),  # the package root is the top's façade
    }
    if "bpy" in sys.modules:
        versions["bpy"] = sys.modules["bpy"].app.version_string
    return versions


def chunk_done(chunk: Chunk, out_dir: Path) -> bool:
    """A chunk is done when its shard and sidecar both exist (the shard is renamed last)."""
    return (out_dir / chunk.name).is_file() and (out_dir / shards.sidecar_name(chunk.name)).is_file()


def stale_shard(chunk: Chunk, out_dir: Path) -> str | None:
    """Why a done chunk's shard no longer matches its sidecar (size, then SHA-256), or None if it does."""
    path = out_dir / chunk.name
    sidecar = json.loads((out_dir / shards.sidecar_name(chunk.name)).read_text())
    size = path.stat().st_size
    if "bytes" in sidecar and size != sidecar["bytes"]:
        return f"{size} bytes, its sidecar says {sidecar['bytes']}"
    digest = shards.file_sha256(path)
    if digest != sidecar["sha256"]:
        return f"SHA-256 {digest[:12]}… differs from its sidecar's {sidecar['sha256'][:12]}…"
    return None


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
        "schema_version": shards.SCHEMA_VERSION,
        "format": "pun-lightning NUM shards",
        **header,
        "num_anchors": {str(nside): 12 * nside * nside for nside in header["nsides"]},
        "metrics": sidecars[0]["metrics"] if sidecars else [],
        "lpips_unavailable_reason": sidecars[0]["lpips_unavailable_reason"] if sidecars else None,
        "versions": sidecars[0]["versions"] if sidecars else package_versions(),
        "splits": splits,
        "shards": {
            sidecar["shard"]: {
                key: sidecar[key] for key in ("split", "samples", "objects", "sha256", "bytes") if key in sidecar
            }  # sidecars before sizes were recorded have no "bytes"
            for sidecar in sidecars
        },
        "failures": [failure for sidecar in sidecars for failure in sidecar["failures"]],
    }
    write_json(out_dir / shards.MANIFEST_FILE, manifest)
    return manifest


class FolderInUseError(ValueError):
    """An output folder holds another producer's or another config's data (the message says what)."""


#: The names a dataset's producers write (``pun_lightning.formats.shards``): shards ``<split>-<chunk>.tar``,
#: their sidecars ``.json``, the records, and the temporary files of each. Nothing else is the dataset's.
_DATASET_NAME = re.compile(
    rf"((?:{'|'.join(shards.SPLITS)})-\d{{6}}\.(?:tar|json)"
    rf"|{re.escape(shards.GENERATION_FILE)}|{re.escape(shards.MANIFEST_FILE)})(?:\.tmp)?"
)


def _dataset_files(out_dir: Path) -> list[Path]:
    """What a dataset folder's producers write (``_DATASET_NAME``): shards, sidecars, the records and their
    temporary files; plain files only (a link of that name is not the dataset's)."""
    return sorted(path for path in out_dir.iterdir()
                  if _DATASET_NAME.fullmatch(path.name) and path.is_file() and not path.is_symlink())  # fmt: skip


def clear_folder(out_dir: Path) -> list[Path]:
    """Remove the dataset files of ``out_dir`` (``_dataset_files``: nothing else); returns what was removed.
    Called only by a run that holds the folder with nobody else writing (``hold_folder(overwrite=True)``)."""
    removed = _dataset_files(out_dir) if out_dir.is_dir() else []
    for file in removed:
        file.unlink()
    return removed


def differing_keys(old: dict[str, Any], new: dict[str, Any]) -> list[str]:
    """The top-level keys whose values differ between two recorded configs (for the refusals)."""
    return sorted(key for key in set(old) | set(new) if old.get(key) != new.get(key))


def claim_folder(out_dir: Path, producer: str, config: dict[str, Any], overwrite: bool = False) -> dict[str, Any]:
    """Check that ``out_dir`` is empty or holds ``producer``'s data made with ``config``; return the record.

    The record (``generation.json``: schema version, producer, config) is written by ``record_folder``
    once the inputs have been validated, so a run that fails to start leaves the folder as it was.
    With ``overwrite`` nothing is checked and nothing removed here: the dataset files are removed by
    ``clear_folder`` once the run holds the folder (``hold_folder``), never while another run writes it.

    Raises:
        FolderInUseError: the folder holds data of another producer, another config, or of no known
            producer (shards without a record), naming what is there.
    """
    record = {"schema_version": shards.SCHEMA_VERSION, "producer": producer, "config": config}
    path = out_dir / shards.GENERATION_FILE
    existing = _dataset_files(out_dir) if out_dir.is_dir() else []
    if overwrite:
        return record
    if path.is_file():
        recorded = json.loads(path.read_text())
        recorded.setdefault("producer", "generate")  # records from before producers were named
        if recorded["producer"] != producer:
            raise FolderInUseError(f"{path}: this folder holds a dataset made by `{recorded['producer']}`, not "
                                   f"`{producer}`; use another folder, or --overwrite to replace it")  # fmt: skip
        if recorded != record:
            differing = differing_keys(recorded.get("config", {}), record["config"])
            raise FolderInUseError(
                f"{path}: this folder holds a dataset made with a different config (keys {differing} differ); "
                "use another out_dir, the same config to resume, or --overwrite to replace it"
            )
    elif existing:
        names = ", ".join(file.name for file in existing[:3]) + (" ..." if len(existing) > 3 else "")
        raise FolderInUseError(f"{out_dir}: holds files of no recorded dataset ({names}); use an empty folder, or "
                               "--overwrite to replace them")  # fmt: skip
    return record


#: The files of ``hold_folder`` (hidden, no dataset suffix: ``claim_folder`` does not count them).
_CLAIM_FILE, _ACTIVE_LOCK, _START_LOCK = ".generate-claim", ".generate-active.lock", ".generate-start.lock"


@contextlib.contextmanager
def hold_folder(out_dir: Path, record: dict[str, Any], part: int = 0, parts: int = 1,
                overwrite: bool = False) -> Iterator[None]:  # fmt: skip
    """Hold ``out_dir`` for one ``generate`` run (part ``part`` of ``parts``) while it writes.

    Parts of one job array write one folder at once, so the hold is shared by the runs of one config:
    a run of another config, or a second run of the same part, is refused (``FolderInUseError``)
    while one holds it. Two configs written into one folder both started and both failed at the end,
    and a shard of the wrong config stayed. Advisory ``flock`` locks, let go when the process ends
    (a killed run holds nothing): ``.generate-active.lock`` (shared by every running part),
    ``.generate-part-<i>-of-<n>.lock`` (one run per part) and ``.generate-claim`` (the running config).

    ``overwrite``: the folder's dataset files are removed (``clear_folder``) once this run holds it
    alone; while another run writes it, the run is refused and nothing is removed (the second of two
    ``--overwrite`` runs deleted the first's finished shards, then was refused; the first died). With
    several parts, overwriting is refused: each part would remove the others' shards.
    """
    if overwrite and parts > 1:
        raise FolderInUseError(f"{out_dir}: --overwrite with {parts} parts: each part would remove the shards the "
                               "others wrote; clear the folder once (one run with --overwrite and --num-shards 1, "
                               "stopped after it starts, or remove the dataset files), then run the parts")  # fmt: skip
    out_dir.mkdir(parents=True, exist_ok=True)
    part_lock = out_dir / f".generate-part-{part}-of-{parts}.lock"
    with open(out_dir / _START_LOCK, "a+") as start, open(out_dir / _ACTIVE_LOCK, "a+") as active, \
            open(part_lock, "a+") as mine:  # fmt: skip
        fcntl.flock(start, fcntl.LOCK_EX)  # one run at a time through the checks below
        try:
            try:
                fcntl.flock(active, fcntl.LOCK_EX | fcntl.LOCK_NB)
                if overwrite:  # nobody is writing, and nobody can start until the start lock is let go
                    clear_folder(out_dir)
                (out_dir / _CLAIM_FILE).write_text(json.dumps(record))  # nobody is writing: the folder is ours
            except BlockingIOError:  # other runs are writing: they must be parts of this config
                if overwrite:
                    raise FolderInUseError(f"{out_dir}: another generate run is writing this folder; --overwrite "
                                           "would remove what it wrote: wait for it to end") from None  # fmt: skip
                claimed = json.loads((out_dir / _CLAIM_FILE).read_text() or "{}")
                if claimed != record:
                    differing = differing_keys(claimed.get("config", {}), record["config"])
                    raise FolderInUseError(f"{out_dir}: another generate run is writing this folder with another "
                                           f"config (keys {differing} differ); wait for it, or use another "
                                           "out_dir") from None  # fmt: skip
            fcntl.flock(active, fcntl.LOCK_SH)  # held (shared) until this run ends
            try:
                fcntl.flock(mine, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                raise FolderInUseError(f"{out_dir}: part {part + 1}/{parts} is being written by another generate "
                                       f"run ({part_lock}); wait for it") from None  # fmt: skip
        finally:
            fcntl.flock(start, fcntl.LOCK_UN)
        yield


def record_folder(out_dir: Path, record: dict[str, Any]) -> None:
    """Write the record ``claim_folder`` returned, if it is not there yet (after the inputs are validated)."""
    if not (out_dir / shards.GENERATION_FILE).is_file():
        write_json(out_dir / shards.GENERATION_FILE, record)


def generation_record(config: GenerateConfig) -> dict[str, Any]:
    """The config a generated folder records (``out_dir`` left out: the folder may move)."""
    data = config.to_dict()
    data.pop("out_dir")
    return data


def merge(out_dir: str | Path) -> dict[str, Any]:
    """Write ``manifest.json`` from the generation config and every chunk's sidecar.

    Raises:
        FileNotFoundError: the folder has no ``generation.json``, or a planned chunk is missing
            (the message names it and the part that makes it).
    """
    out_dir = Path(out_dir)
    generation_path = out_dir / shards.GENERATION_FILE
    if not generation_path.is_file():
        raise FileNotFoundError(
            f"{generation_path}: missing; is {out_dir} a folder made by `python -m data_gen generate`?"
        )
    recorded = json.loads(generation_path.read_text())
    if recorded.get("producer", "generate") != "generate":
        raise FolderInUseError(f"{generation_path}: made by `{recorded['producer']}`, whose manifest is written "
                               "when it finishes; merge combines the parts of `generate`")  # fmt: skip
    config = config_from_dict({**recorded["config"], "out_dir": str(out_dir)})
    chunks = plan_chunks(config)
    missing = [chunk.name for chunk in chunks if not chunk_done(chunk, out_dir)]
    if missing:
        raise FileNotFoundError(
            f"{out_dir}: {len(missing)} of {len(chunks)} shards are not done yet, e.g. {missing[:3]}"
        )
    sidecars = [json.loads((out_dir / shards.sidecar_name(chunk.name)).read_text()) for chunk in chunks]
    header = {
        "config": recorded["config"],
        "frame": "z_up",
        "image_size_px": config.render.resolution_px,
        "nsides": list(config.nsides),
        "views_per_object": len(config.view_indices),
    }
    return write_manifest(out_dir, header, sidecars)
