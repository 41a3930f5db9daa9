"""A contact sheet of procedural objects: ``python -m data_gen.gallery --out docs/images/procedural_gallery.png``.

One row per category and one column per instance, rendered from the same viewpoint, composited on
white. Used for the rendering doc page and to eyeball new generators.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from data_gen.objects.procedural import CATEGORIES
from data_gen.objects.sources import procedural_objects
from data_gen.render import BlenderRenderer, RenderSettings
from pun_lightning.geometry import DEFAULT_RADIUS_M, look_at, spherical_to_cartesian


def render_gallery(
    categories: list[str], instances: int, resolution_px: int, samples: int, theta_deg: float, phi_deg: float, seed: int
) -> Image.Image:
    """A (rows = categories) × (columns = instances) grid, with the category name on each row."""
    pose = look_at(spherical_to_cartesian(np.radians(theta_deg), np.radians(phi_deg), DEFAULT_RADIUS_M))
    label_px = 90
    sheet = Image.new("RGB", (label_px + instances * resolution_px, len(categories) * resolution_px), "white")
    draw = ImageDraw.Draw(sheet)
    with BlenderRenderer(RenderSettings(resolution_px=resolution_px, samples=samples)) as renderer:
        for row, category in enumerate(categories):
            draw.text((6, row * resolution_px + resolution_px // 2 - 6), category, fill="black")
            for ref in procedural_objects([category], instances_per_category=instances, seed=seed):
                renderer.load(ref)
                tile = renderer.render(pose).rgb_white[0]
                image = Image.fromarray(np.round(tile * 255).astype(np.uint8))
                sheet.paste(image, (label_px + ref.index * resolution_px, row * resolution_px))
    return sheet


def main(args: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True, help="PNG to write")
    parser.add_argument("--categories", nargs="*", default=list(CATEGORIES), help="categories (default: all)")
    parser.add_argument("--instances", type=int, default=4, help="instances per category")
    parser.add_argument("--resolution-px", type=int, default=128)
    parser.add_argument("--samples", type=int, default=32)
    parser.add_argument("--theta-deg", type=float, default=60.0, help="camera polar angle from +Z")
    parser.add_argument("--phi-deg", type=float, default=300.0, help="camera azimuth")
    parser.add_argument("--seed", type=int, default=0)
    options = parser.parse_args(args)
    sheet = render_gallery(
        options.categories,
        options.instances,
        options.resolution_px,
        options.samples,
        options.theta_deg,
        options.phi_deg,
        options.seed,
    )
    options.out.parent.mkdir(parents=True, exist_ok=True)
    sheet.save(options.out)
    print(f"wrote {options.out} ({sheet.width}×{sheet.height})")


if __name__ == "__main__":
    main()
