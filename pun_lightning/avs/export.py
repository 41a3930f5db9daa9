"""Export a selection as a NeRF / nerfstudio dataset folder, so an external NeRF or 3DGS trainer can score it.

Layout (``write_transforms`` of ``pun_lightning.geometry``: OpenGL camera-to-world, nerfstudio's
convention)::

    <folder>/transforms.json         the selected views (train)
    <folder>/images/NNNN.png         RGBA, straight sRGB colour and alpha (``white_background``)
    <folder>/eval/transforms.json    the 40 evaluation views (test)
    <folder>/eval/images/NNNN.png

``transforms.json`` also records ``aabb_scale: 1`` (the object fits the unit cube) and the
selection's method, seed and object.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from PIL import Image

from pun_lightning.geometry import CameraSet, write_transforms
from pun_lightning.views import Views, to_uint8


def _write_views(folder: Path, views: Views, extra: dict[str, Any]) -> Path:
    (folder / "images").mkdir(parents=True, exist_ok=True)
    paths = []
    for index, rgba in enumerate(views.rgba):
        relative = f"images/{index:04d}.png"
        Image.fromarray(to_uint8(rgba), "RGBA").save(folder / relative)
        paths.append(relative)
    k = views.intrinsics
    size = views.resolution_px
    cameras = CameraSet(views.c2w, size, size, float(k[0, 0]), float(k[1, 1]), float(k[0, 2]), float(k[1, 2]),
                        tuple(paths))  # fmt: skip
    return write_transforms(folder / "transforms.json", cameras, {"aabb_scale": 1, "white_background": True,
                                                                  **extra})  # fmt: skip


def _is_selection_log(path: Path) -> bool:
    """Whether ``path`` is a selection log (``select`` writes its log beside its export by default)."""
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError):
        return False
    return isinstance(data, dict) and {"format_version", "steps", "method"} <= set(data)


def export_files(folder: Path) -> list[Path]:
    """The files an earlier export wrote in ``folder`` (its ``transforms.json`` files and the images they
    list), which a new export removes so that it replaces the earlier one whole (a 4-view export over a
    20-view one left 16 stale images); selection logs beside them are kept. ``ValueError`` when
    ``folder`` holds anything else (it is not an export: nothing is removed)."""
    present = sorted(path for path in folder.rglob("*") if path.is_file()) if folder.is_dir() else []
    owned: set[Path] = set()
    for sub in (folder, folder / "eval"):
        transforms = sub / "transforms.json"
        if not transforms.is_file():
            continue
        try:
            frames = json.loads(transforms.read_text())["frames"]
            owned |= {transforms, *(sub / frame["file_path"] for frame in frames)}
        except (ValueError, KeyError, TypeError):
            break
    others = [path for path in present
              if path not in owned and not (path.parent == folder and _is_selection_log(path))]  # fmt: skip
    if others:
        first = others[0].relative_to(folder)
        more = " ..." if len(others) > 1 else ""
        raise ValueError(
            f"--export {folder}: holds files that are not a selection export ({first}{more}); export "
            "into an empty folder or into an earlier export"
        )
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
