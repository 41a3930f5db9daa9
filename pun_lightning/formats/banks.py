"""The view-bank format: the pre-rendered environment of one object, read without bpy.

Written by ``python -m data_gen bank``; read by selection (``pun_lightning.avs.BankEnvironment``).
One folder per object:

================  ==============================================================================
file              content
================  ==============================================================================
``bank.json``     ``object`` (name, category, instance_id, source), ``radius_m``, ``fov_deg``,
                  ``resolution_px``, ``render`` (the Blender settings), ``num_views``,
                  ``sampler`` (how the dense directions were made), ``format_version``
``bank.npz``      ``c2w`` (N, 4, 4) float64, ``rgba`` (N, H, W, 4) uint8 (straight sRGB colour and
                  alpha), ``image`` (N, H, W, 3) uint8 (UPNet's input, ``upnet_image`` of the float
                  render: the pixels a NUM sample's ``input.png`` holds), ``depth`` (N, H, W)
                  float32 (``inf`` = background): the dense views; ``eval_c2w``, ``eval_rgba``,
                  ``eval_image``, ``eval_depth``: the 40 evaluation views
                  (``pun_lightning.geometry.load_eval_poses``) at the bank's resolution;
                  ``vertices`` (V, 3) float64 and ``faces`` (F, 3) int64: the normalised mesh
``pool-r<R>.npz``  optional: a view pool, the same dense directions rendered at camera distance
                  ``R`` (three decimals, ``pool-r2.000.npz``): ``c2w``, ``rgba``, ``image``, ``depth``
                  as above. Made by the bank config's ``pool_radii``, read by a method that observes
                  at another radius than the bank's (the reference's baselines at radius 2,
                  ``pun_lightning.avs.plans``); the evaluation views stay at ``radius_m``.
``holdout.npz``   optional: the held-out evaluation grid (``pun_lightning.geometry.holdout_c2w``:
                  a lattice under the object's own random rotation, at ``radius_m``, rendered like
                  the evaluation views): ``c2w``, ``rgba``, ``image``, ``depth``. Made by the bank
                  config's ``holdout_views``, read by ``evaluate``'s ``holdout_views``.
================  ==============================================================================

Colour is in the space the model was trained on (the data config's ``render.color_space``, sRGB by
default). The folder is written under a temporary name and renamed when complete. Format version 1
had no ``image``: UPNet's input was re-made from the 8-bit RGBA, a level off at edge pixels, so
version-1 banks are refused with the command that rebuilds them.
"""

from __future__ import annotations

import dataclasses
import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from pun_lightning.geometry import holdout_c2w, intrinsics
from pun_lightning.views import Views, to_uint8

BANK_JSON, BANK_NPZ = "bank.json", "bank.npz"
BANK_FORMAT_VERSION = 2
_BANK_ARRAYS = ("c2w", "rgba", "image", "depth", "eval_c2w", "eval_rgba", "eval_image", "eval_depth", "vertices",
                "faces")  # fmt: skip


class BankError(ValueError):
    """A view bank folder that is missing, incomplete or inconsistent (the message names the file)."""


def bank_folder_name(category: str, instance_id: str) -> str:
    """The folder of an object's bank: ``<category>__<instance_id>`` (slashes become dashes)."""
    return f"{category}__{instance_id.replace('/', '-')}"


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


def save_bank(
    path: str | Path, meta: dict[str, Any], views: Views, eval_views: Views, vertices: np.ndarray, faces: np.ndarray
) -> Path:
    """Write a bank folder atomically (``<path>.tmp`` then rename); returns the folder. A folder already
    at ``path`` is refused before anything is written (a complete bank, or an incomplete one:
    ``incomplete_bank``)."""
    path = Path(path)
    if path.exists():
        raise FileExistsError(f"{path}: a bank is already there; remove it to rebuild")
    temporary = path.with_name(path.name + ".tmp")
    temporary.mkdir(parents=True, exist_ok=True)
    np.savez(
        temporary / BANK_NPZ,
        c2w=views.c2w,
        rgba=to_uint8(views.rgba),
        image=views.image,
        depth=views.depth.astype(np.float32),
        eval_c2w=eval_views.c2w,
        eval_rgba=to_uint8(eval_views.rgba),
        eval_image=eval_views.image,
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


def pool_file(radius_m: float) -> str:
    """The file name of a bank's view pool at ``radius_m`` (``pool-r2.000.npz``)."""
    return f"pool-r{radius_m:.3f}.npz"


def _save_views(target: Path, views: Views) -> Path:
    """Write ``views`` to ``target`` (an extra file of a bank: a pool, the held-out grid) through a
    temporary file and a rename, so a killed run leaves no half-written file."""
    temporary = target.with_name(target.name + ".tmp.npz")
    np.savez(
        temporary, c2w=views.c2w, rgba=to_uint8(views.rgba), image=views.image, depth=views.depth.astype(np.float32)
    )
    temporary.replace(target)
    return target


def _load_views(bank: ViewBank, path: Path) -> Views:
    """The views of an extra file of ``bank`` (``_save_views``); ``BankError`` naming it when unreadable."""
    try:
        with np.load(path) as data:
            c2w, rgba, image, depth = (data[key] for key in ("c2w", "rgba", "image", "depth"))
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as error:
        raise BankError(f"{path}: cannot be read ({error}); remove it and run the bank config again") from error
    if not (len(c2w) == len(rgba) == len(image) == len(depth)) or rgba.shape[1:3] != depth.shape[1:]:
        raise BankError(f"{path}: inconsistent shapes {c2w.shape}, {rgba.shape}, {image.shape}, {depth.shape}; "
                        "remove it and run the bank config again")  # fmt: skip
    k = intrinsics(bank.meta["fov_deg"], bank.meta["resolution_px"])
    return Views(c2w.astype(np.float64), rgba.astype(np.float32) / 255.0, depth.astype(np.float32), k, image)


def save_pool(path: str | Path, radius_m: float, views: Views) -> Path:
    """Write the view pool of the bank at ``path`` at ``radius_m``; returns the file."""
    return _save_views(Path(path) / pool_file(radius_m), views)


def load_pool(bank: ViewBank, radius_m: float) -> Views:
    """The bank's view pool at ``radius_m``; raises ``BankError`` naming the file and the config key that
    renders it when it is absent, and when its cameras are not at that distance."""
    path = bank.path / pool_file(radius_m)
    if not path.is_file():
        raise BankError(
            f"{path}: this bank has no view pool at radius {radius_m:g} (a method observes there); "
            f"add {radius_m:g} to the bank config's pool_radii and run `python -m data_gen bank "
            "--config ...` again: it renders only the missing pools"
        )
    views = _load_views(bank, path)
    distance = np.linalg.norm(views.c2w[:, :3, 3], axis=-1)
    if not np.allclose(distance, radius_m, atol=1e-4):
        raise BankError(f"{path}: {len(views)} poses at distances {distance.min():.4f}–{distance.max():.4f}, "
                        f"expected radius {radius_m}")  # fmt: skip
    return views


HOLDOUT_NPZ = "holdout.npz"


def save_holdout(path: str | Path, views: Views) -> Path:
    """Write the held-out evaluation grid of the bank at ``path``; returns the file."""
    return _save_views(Path(path) / HOLDOUT_NPZ, views)


def load_holdout(bank: ViewBank, count: int) -> Views:
    """The bank's held-out evaluation grid of ``count`` views; ``BankError`` naming the file and the bank
    config key that renders it when it is absent, and when its poses are not the object's grid of
    ``count`` (``geometry.holdout_c2w``): a file is trusted by its poses, not by its name."""
    path = bank.path / HOLDOUT_NPZ
    again = (f"set holdout_views: {count} in the bank config and run `python -m data_gen bank --config ...` again: "
             "it renders only the missing grids")  # fmt: skip
    if not path.is_file():
        raise BankError(f"{path}: this bank has no held-out evaluation grid (evaluate's holdout_views: {count}); "
                        + again)  # fmt: skip
    views = _load_views(bank, path)
    expected = holdout_c2w(float(bank.meta["radius_m"]), count, bank.name)
    if views.c2w.shape != expected.shape or not np.allclose(views.c2w, expected, atol=1e-6):
        raise BankError(f"{path}: its {len(views)} poses are not {bank.name}'s held-out grid of {count} views; "
                        "remove it and " + again)  # fmt: skip
    return views


def incomplete_bank(path: str | Path) -> str | None:
    """Why ``path`` is a bank folder cut short (one of ``bank.json`` and ``bank.npz`` without the other),
    or None (a complete bank, or no bank at all)."""
    path = Path(path)
    present = [name for name in (BANK_JSON, BANK_NPZ) if (path / name).is_file()]
    if len(present) == 1:
        absent = BANK_NPZ if present == [BANK_JSON] else BANK_JSON
        return f"an incomplete view bank: {present[0]} without {absent}; remove the folder to render it again"
    return None


def is_bank(path: str | Path) -> bool:
    """Whether ``path`` is a complete bank folder."""
    path = Path(path)
    return (path / BANK_JSON).is_file() and (path / BANK_NPZ).is_file()


def load_bank(path: str | Path) -> ViewBank:
    """Read a bank folder; raises ``BankError`` naming the file for anything missing or inconsistent."""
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
                        f"{BANK_FORMAT_VERSION}; remove the folder and rebuild it with `python -m data_gen "
                        "bank --config ...` (evaluate rebuilds a missing banks folder)")  # fmt: skip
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
        c2w, rgba, image, depth = (arrays[prefix + name] for name in ("c2w", "rgba", "image", "depth"))
        if (not (len(c2w) == len(rgba) == len(image) == len(depth)) or rgba.shape[1:3] != depth.shape[1:]
                or image.shape != (*rgba.shape[:-1], 3) or image.dtype != np.uint8):  # fmt: skip
            raise BankError(f"{path / BANK_NPZ}: {prefix or 'dense '}views have inconsistent shapes "
                            f"{c2w.shape}, {rgba.shape}, {image.shape} {image.dtype}, {depth.shape}")  # fmt: skip
        return Views(c2w.astype(np.float64), rgba.astype(np.float32) / 255.0, depth.astype(np.float32), k, image)

    bank = ViewBank(path, meta, views(""), views("eval_"), arrays["vertices"], arrays["faces"])
    if len(bank.views) != meta.get("num_views"):
        raise BankError(f"{path / BANK_JSON}: num_views={meta.get('num_views')} but {BANK_NPZ} has {len(bank.views)}")
    return bank


def across_categories(names: list[str]) -> list[str]:
    """Object names (``category/instance`` or bank folders ``category__instance``) reordered one
    category at a time: the first instance of every category (categories in name order), then the
    second, and so on. The first N of this order are what ``max_objects: N`` takes, in ``bank`` and in
    ``evaluate`` alike, so a few objects span the categories (three held-out objects: car, chair, car)
    and the choice does not depend on which other banks a folder already holds."""
    by_category: dict[str, list[str]] = {}
    for name in sorted(names):
        category = name.replace("__", "/", 1).split("/", 1)[0]
        by_category.setdefault(category, []).append(name)
    rounds = max((len(group) for group in by_category.values()), default=0)
    return [group[i] for i in range(rounds) for group in by_category.values() if i < len(group)]


def find_incomplete_banks(root: str | Path) -> dict[Path, str]:
    """The incomplete bank folders directly under ``root`` (``incomplete_bank``), with the reason."""
    root = Path(root)
    folders = sorted(path for path in root.glob("*") if path.is_dir()) if root.is_dir() else []
    return {path: reason for path in folders if (reason := incomplete_bank(path)) is not None}


def find_banks(root: str | Path) -> list[Path]:
    """Bank folders at or directly under ``root`` (sorted); raises ``BankError`` when there are none."""
    root = Path(root)
    if is_bank(root):
        return [root]
    banks = sorted(path for path in root.glob("*") if is_bank(path)) if root.is_dir() else []
    if not banks:
        raise BankError(f"{root}: no view banks here (make them with `python -m data_gen bank --config ...`)")
    return banks
