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


def export_nerf_dataset(folder: str | Path, views: Views, eval_views: Views | None = None,
                        extra: dict[str, Any] | None = None) -> Path:  # fmt: skip
    """Write the folder (see the module docstring); returns the train ``transforms.json``."""
    folder = Path(folder)
    path = _write_views(folder, views, extra or {})
    if eval_views is not None:
        _write_views(folder / "eval", eval_views, {**(extra or {}), "split": "eval"})
    return path
