"""Observations and view banks: what an environment returns, and the pre-rendered form of it.

``Views`` is a batch of rendered observations of one object (poses, straight RGBA, depth, shared
intrinsics). A *view bank* is the pre-rendered environment of one object, written by
``python -m data_gen bank`` and read here without bpy. One folder per object:

================  ==============================================================================
file              content
================  ==============================================================================
``bank.json``     ``object`` (name, category, instance_id, source), ``radius_m``, ``fov_deg``,
                  ``resolution_px``, ``render`` (the Blender settings), ``num_views``,
                  ``sampler`` (how the dense directions were made), ``format_version``
``bank.npz``      ``c2w`` (N, 4, 4) float64, ``rgba`` (N, H, W, 4) uint8 (straight sRGB colour and
                  alpha), ``depth`` (N, H, W) float32 (``inf`` = background): the dense views;
                  ``eval_c2w``, ``eval_rgba``, ``eval_depth``: the 40 evaluation views
                  (``pun_lightning.geometry.load_eval_poses``) at the bank's resolution;
                  ``vertices`` (V, 3) float64 and ``faces`` (F, 3) int64: the normalised mesh
================  ==============================================================================

Colour is in the space the model was trained on (the data config's ``render.color_space``, sRGB by
default), and the white composite ``rgb·α + (1 − α)`` is what UPNet reads (``input.png`` of a NUM
sample). The folder is written under a temporary name and renamed when complete.
"""

from __future__ import annotations

import dataclasses
import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

BANK_JSON, BANK_NPZ = "bank.json", "bank.npz"
BANK_FORMAT_VERSION = 1
_BANK_ARRAYS = ("c2w", "rgba", "depth", "eval_c2w", "eval_rgba", "eval_depth", "vertices", "faces")


class BankError(ValueError):
    """A view bank folder that is missing, incomplete or inconsistent (the message names the file)."""


@dataclasses.dataclass(frozen=True)
class Views:
    """Rendered views of one object.

    Attributes:
        c2w: (N, 4, 4) camera-to-world poses (OpenGL convention, ``pun_lightning.geometry.cameras``).
        rgba: (N, H, W, 4) float32 straight colour and alpha in [0, 1].
        depth: (N, H, W) float32 depth along −Z, ``inf`` on the background.
        intrinsics: (3, 3) pinhole ``K`` in pixels, shared by all views.
    """

    c2w: np.ndarray
    rgba: np.ndarray
    depth: np.ndarray
    intrinsics: np.ndarray

    def __len__(self) -> int:
        return len(self.c2w)

    @property
    def directions(self) -> np.ndarray:
        """(N, 3) unit directions from the object centre to the cameras."""
        centres = self.c2w[:, :3, 3]
        return centres / np.linalg.norm(centres, axis=-1, keepdims=True)

    @property
    def image(self) -> np.ndarray:
        """(N, H, W, 3) float32 colour composited on white (what UPNet reads)."""
        alpha = self.rgba[..., 3:4]
        return (self.rgba[..., :3] * alpha + (1.0 - alpha)).astype(np.float32)

    @property
    def resolution_px(self) -> int:
        return int(self.rgba.shape[2])

    def __getitem__(self, index) -> Views:
        index = np.atleast_1d(np.asarray(index))
        return Views(self.c2w[index], self.rgba[index], self.depth[index], self.intrinsics)

    @staticmethod
    def concatenate(parts: list[Views]) -> Views:
        if not parts:
            raise ValueError("no views to concatenate")
        return Views(
            np.concatenate([p.c2w for p in parts]),
            np.concatenate([p.rgba for p in parts]),
            np.concatenate([p.depth for p in parts]),
            parts[0].intrinsics,
        )


@dataclasses.dataclass(frozen=True)
class ViewBank:
    """A loaded view bank (see the module docstring for the files)."""

    path: Path
    meta: dict[str, Any]
    views: Views
    eval_views: Views
    vertices: np.ndarray
    faces: np.ndarray

    @property
    def name(self) -> str:
        return self.meta["object"]["name"]


def to_uint8(values: np.ndarray) -> np.ndarray:
    """[0, 1] floats → 8-bit values (round to nearest), as banks, PNG exports and UPNet's input use."""
    return np.clip(np.rint(np.asarray(values) * 255.0), 0, 255).astype(np.uint8)


def save_bank(
    path: str | Path, meta: dict[str, Any], views: Views, eval_views: Views, vertices: np.ndarray, faces: np.ndarray
) -> Path:
    """Write a bank folder atomically (``<path>.tmp`` then rename); returns the folder."""
    path = Path(path)
    temporary = path.with_name(path.name + ".tmp")
    temporary.mkdir(parents=True, exist_ok=True)
    np.savez(
        temporary / BANK_NPZ,
        c2w=views.c2w,
        rgba=to_uint8(views.rgba),
        depth=views.depth.astype(np.float32),
        eval_c2w=eval_views.c2w,
        eval_rgba=to_uint8(eval_views.rgba),
        eval_depth=eval_views.depth.astype(np.float32),
        vertices=np.asarray(vertices, np.float64),
        faces=np.asarray(faces, np.int64),
    )
    meta = {**meta, "format_version": BANK_FORMAT_VERSION, "num_views": len(views)}
    (temporary / BANK_JSON).write_text(json.dumps(meta, indent=2))
    if path.exists():
        raise FileExistsError(f"{path}: a bank is already there; remove it to rebuild")
    temporary.rename(path)
    return path


def is_bank(path: str | Path) -> bool:
    """Whether ``path`` is a complete bank folder."""
    path = Path(path)
    return (path / BANK_JSON).is_file() and (path / BANK_NPZ).is_file()


def load_bank(path: str | Path) -> ViewBank:
    """Read a bank folder; raises ``BankError`` naming the file for anything missing or inconsistent."""
    from pun_lightning.geometry import intrinsics

    path = Path(path)
    if not is_bank(path):
        raise BankError(f"{path}: not a view bank (needs {BANK_JSON} and {BANK_NPZ}; make one with "
                        "`python -m data_gen bank --config ...`)")  # fmt: skip
    try:
        meta = json.loads((path / BANK_JSON).read_text())
    except json.JSONDecodeError as error:
        raise BankError(f"{path / BANK_JSON}: not valid JSON ({error})") from error
    if meta.get("format_version") != BANK_FORMAT_VERSION:
        raise BankError(f"{path / BANK_JSON}: format_version {meta.get('format_version')!r}, expected "
                        f"{BANK_FORMAT_VERSION}")  # fmt: skip
    try:
        with np.load(path / BANK_NPZ) as data:
            missing = [key for key in _BANK_ARRAYS if key not in data.files]
            if missing:
                raise BankError(f"{path / BANK_NPZ}: missing arrays {missing}")
            arrays = {key: data[key] for key in _BANK_ARRAYS}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as error:
        if isinstance(error, BankError):
            raise
        raise BankError(f"{path / BANK_NPZ}: cannot be read ({error})") from error
    k = intrinsics(meta["fov_deg"], meta["resolution_px"])

    def views(prefix: str) -> Views:
        c2w, rgba, depth = (arrays[prefix + name] for name in ("c2w", "rgba", "depth"))
        if not (len(c2w) == len(rgba) == len(depth)) or rgba.shape[1:3] != depth.shape[1:]:
            raise BankError(f"{path / BANK_NPZ}: {prefix or 'dense '}views have inconsistent shapes "
                            f"{c2w.shape}, {rgba.shape}, {depth.shape}")  # fmt: skip
        return Views(c2w.astype(np.float64), rgba.astype(np.float32) / 255.0, depth.astype(np.float32), k)

    bank = ViewBank(path, meta, views(""), views("eval_"), arrays["vertices"], arrays["faces"])
    if len(bank.views) != meta.get("num_views"):
        raise BankError(f"{path / BANK_JSON}: num_views={meta.get('num_views')} but {BANK_NPZ} has {len(bank.views)}")
    return bank


def find_banks(root: str | Path) -> list[Path]:
    """Bank folders at or directly under ``root`` (sorted); raises ``BankError`` when there are none."""
    root = Path(root)
    if is_bank(root):
        return [root]
    banks = sorted(path for path in root.glob("*") if is_bank(path)) if root.is_dir() else []
    if not banks:
        raise BankError(f"{root}: no view banks here (make them with `python -m data_gen bank --config ...`)")
    return banks
