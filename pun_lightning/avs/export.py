"""Export a selection as a NeRF / nerfstudio dataset folder, so an external NeRF or 3DGS trainer can score it.

Layout (``write_transforms`` of ``pun_lightning.geometry``: OpenGL camera-to-world, nerfstudio's
convention)::

    <folder>/transforms.json         the selected views (train)
    <folder>/images/NNNN.png         RGBA, straight sRGB colour and alpha (``white_background``)
    <folder>/eval/transforms.json    the 40 evaluation views (test)
    <folder>/eval/images/NNNN.png

``transforms.json`` also records ``aabb_scale: 1`` (the object fits the unit cube), the
selection's method, seed and object, and ``EXPORT_MARK``: what tells an export of this project from
a user's own nerfstudio folder.

An export never removes or overwrites a file it did not write. A new export into the folder of an
earlier one replaces it whole (the earlier ``transforms.json`` files, carrying ``EXPORT_MARK``, and
the ``images/NNNN.png`` they list inside the folder); a folder that holds anything else (a
``transforms.json`` without the mark, any other file) is refused before anything is written or
removed, and so is an ``images`` or ``eval`` folder that is a symbolic link (writing through it
would overwrite files elsewhere). Images are written through a temporary file and a rename, which
replaces a link rather than writing through it.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path
from typing import Any

from PIL import Image

from pun_lightning.geometry import CameraSet, write_transforms
from pun_lightning.views import Views, to_uint8

#: The ``transforms.json`` key that marks a folder as an export of this project (``export_files``).
EXPORT_MARK = "pun_lightning_export"
#: The images an export writes, relative to its ``transforms.json``: the only ones it may remove.
_IMAGE = re.compile(r"images/\d{4}\.png")


def _write_views(folder: Path, views: Views, extra: dict[str, Any]) -> Path:
    (folder / "images").mkdir(parents=True, exist_ok=True)
    paths = []
    for index, rgba in enumerate(views.rgba):
        relative = f"images/{index:04d}.png"
        temporary = folder / f"images/.{index:04d}.png.tmp"
        Image.fromarray(to_uint8(rgba), "RGBA").save(temporary, format="PNG")
        os.replace(temporary, folder / relative)
        paths.append(relative)
    k = views.intrinsics
    size = views.resolution_px
    cameras = CameraSet(views.c2w, size, size, float(k[0, 0]), float(k[1, 1]), float(k[0, 2]), float(k[1, 2]),
                        tuple(paths))  # fmt: skip
    return write_transforms(folder / "transforms.json", cameras, {"aabb_scale": 1, "white_background": True,
                                                                  **extra, EXPORT_MARK: 1})  # fmt: skip


def _is_selection_log(path: Path) -> bool:
    """Whether ``path`` is a selection log (``select`` writes its log beside its export by default)."""
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError):
        return False
    return isinstance(data, dict) and {"format_version", "steps", "method"} <= set(data)


def _refuse(folder: Path, reason: str) -> ValueError:
    return ValueError(f"--export {folder}: {reason}; nothing was removed or written: export into an empty folder "
                      "or into an earlier export of pun-lightning")  # fmt: skip


def export_files(folder: Path) -> list[Path]:
    """The files an earlier export wrote in ``folder``, which a new export removes so that it replaces the
    earlier one whole (a 4-view export over a 20-view one left 16 stale images): its ``transforms.json``
    files that carry ``EXPORT_MARK`` and the ``images/NNNN.png`` they list, plain files inside the
    folder. Selection logs beside them are kept. ``ValueError`` when ``folder`` holds anything else, or
    a folder the export writes into is a symbolic link (nothing is removed)."""
    if not folder.is_dir():
        return []
    for sub in (folder / "images", folder / "eval", folder / "eval" / "images"):
        if sub.is_symlink():
            raise _refuse(folder, f"{sub.relative_to(folder)} is a symbolic link (to {os.readlink(sub)}), and an "
                                  "export writes only inside its folder")  # fmt: skip
    present = sorted(path for path in folder.rglob("*") if path.is_file() or path.is_symlink())
    owned: set[Path] = set()
    for sub in (folder, folder / "eval"):
        transforms = sub / "transforms.json"
        if not transforms.is_file() or transforms.is_symlink():
            continue
        try:
            data = json.loads(transforms.read_text())
            frames = data["frames"] if data.get(EXPORT_MARK) == 1 else None
            files = [sub / frame["file_path"] for frame in frames or [] if _IMAGE.fullmatch(str(frame["file_path"]))]
        except (ValueError, KeyError, TypeError, AttributeError, UnicodeDecodeError):
            frames = None
        if frames is None:  # not one of ours (a user's nerfstudio folder, say): it and its images are theirs
            raise _refuse(folder, f"{transforms.relative_to(folder)} is not an export of pun-lightning (it has no "
                                  f"{EXPORT_MARK!r} key)")  # fmt: skip
        owned |= {transforms, *(path for path in files if path.is_file() and not path.is_symlink())}
    others = [path for path in present
              if path not in owned and not (path.parent == folder and _is_selection_log(path))]  # fmt: skip
    if others:
        first = others[0].relative_to(folder)
        more = " ..." if len(others) > 1 else ""
        raise _refuse(folder, f"holds files that are not a selection export ({first}{more})")
    return [path for path in present if path in owned]


def export_nerf_dataset(folder: str | Path, views: Views, eval_views: Views | None = None,
                        extra: dict[str, Any] | None = None) -> Path:  # fmt: skip
    """Write the folder (see the module docstring); returns the train ``transforms.json``. An earlier
    export there is replaced whole; a folder holding anything else is refused."""
    folder = Path(folder)
    for stale in export_files(folder):
        stale.unlink()
    path = _write_views(folder, views, extra or {})
    if eval_views is not None:
        _write_views(folder / "eval", eval_views, {**(extra or {}), "split": "eval"})
    return path
