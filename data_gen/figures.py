"""Documentation figures, rendered from the real pipeline.

    python -m data_gen.figures gallery --out docs/images/procedural_gallery.png --resolution-px 96
    python -m data_gen.figures umap --out docs/images/umap_example.png
    python -m data_gen.figures framing --out docs/images/framing.png

``gallery``: one row per procedural category, one column per instance, from one viewpoint, at
``objects.scale`` 1 (whole objects in frame; the datasets use 2, where most categories clip at
some views).
``umap``: for one object and input view, the input, three anchors' ground truth and synthesis, and
the view's UMap drawn in polar coordinates (θ radial, φ angular).
``framing``: an official NUM airplane beside a quickstart airplane at ``objects.scale`` 2 (the
default, the paper's framing) and 1 (the framing before), at the same input views, with each row's
object coverage (share of non-white pixels) over all 48 input views.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from data_gen.labels import UMapLabeler
from data_gen.objects.procedural import CATEGORIES
from data_gen.objects.sources import procedural_objects
from data_gen.settings import RenderSettings
from pun_lightning.geometry import (
    DEFAULT_RADIUS_M,
    canonical_anchors,
    look_at,
    look_at_directions,
    spherical_to_cartesian,
    view_anchors,
)
from pun_lightning.plots import new_figure, plot_umap
from pun_lightning.views import to_uint8


def render_gallery(
    categories: list[str], instances: int, resolution_px: int, samples: int, theta_deg: float, phi_deg: float, seed: int
) -> Image.Image:
    """A (rows = categories) × (columns = instances) grid, with the category name on each row."""
    pose = look_at(spherical_to_cartesian(np.radians(theta_deg), np.radians(phi_deg), DEFAULT_RADIUS_M))
    label_px = 90
    sheet = Image.new("RGB", (label_px + instances * resolution_px, len(categories) * resolution_px), "white")
    draw = ImageDraw.Draw(sheet)
    from data_gen.render import BlenderRenderer  # bpy loads where rendering happens, not on import

    with BlenderRenderer(RenderSettings(resolution_px=resolution_px, samples=samples)) as renderer:
        for row, category in enumerate(categories):
            draw.text((6, row * resolution_px + resolution_px // 2 - 6), category, fill="black")
            for ref in procedural_objects([category], instances_per_category=instances, seed=seed):
                renderer.load(dataclasses.replace(ref, scale=1.0))  # whole objects, to show their shapes
                image = Image.fromarray(to_uint8(renderer.render(pose).on_white[0]))
                sheet.paste(image, (label_px + ref.index * resolution_px, row * resolution_px))
    return sheet


def umap_figure(category: str, instance: int, view_index: int, metric: str, resolution_px: int, samples: int):
    """The input view, anchors 0/23/46 (ground truth over synthesis), and the UMap of one object."""
    direction = canonical_anchors(2)[view_index]
    anchors = view_anchors(direction, 2)
    poses = look_at_directions(anchors, DEFAULT_RADIUS_M)
    from data_gen.render import BlenderRenderer  # bpy loads where rendering happens, not on import

    with BlenderRenderer(RenderSettings(resolution_px=resolution_px, samples=samples)) as renderer:
        renderer.load(procedural_objects([category], instances_per_category=instance + 1)[instance])
        view = renderer.render(poses[:1], seed=0)
        truth = renderer.render(poses, seed=1)
    labeler = UMapLabeler()
    synthesized = labeler.synthesizer(view, poses)
    values = labeler(view, truth)[metric].numpy()

    shown = (0, 23, 46)
    figure = new_figure(figsize=(10, 3.4))
    grid = figure.add_gridspec(2, 5, width_ratios=[1, 1, 1, 1, 2.2])
    axes = figure.add_subplot(grid[:, 0])
    axes.imshow(view.on_white[0])
    axes.set_title(f"input: {category} view {view_index}", fontsize=9)
    axes.axis("off")
    for column, anchor in enumerate(shown, start=1):
        for row, (image, label) in enumerate(((truth.on_white[anchor], "truth"), (synthesized[anchor], "synthesis"))):
            axes = figure.add_subplot(grid[row, column])
            axes.imshow(image)
            axes.set_title(f"anchor {anchor} {label}" + (f"\n{metric} {values[anchor]:.1f}" if row else ""), fontsize=8)
            axes.axis("off")
    polar = figure.add_subplot(grid[:, 4], projection="polar")
    scatter = plot_umap(polar, anchors, values, metric, f"UMap ({metric}, 48 anchors)")
    figure.colorbar(scatter, ax=polar, shrink=0.8)
    figure.tight_layout()
    return figure


OFFICIAL_FIXTURE = Path(__file__).resolve().parents[1] / "tests" / "fixtures" / "num_official"


def coverage(image: np.ndarray) -> float:
    """Share of an RGB-on-white image's pixels that are not white (the object's footprint)."""
    return float((np.asarray(image).min(axis=-1) < 250).mean())


def framing_figure(official: Path, views: list[int], samples: int):
    """Rows: the official NUM object's input images, then a quickstart object of its category at scale
    2 and at scale 1, at the same canonical input views (64 px, the NUM size)."""
    from data_gen.objects.sources import SHAPENET_SYNSETS

    (instance,) = sorted(path for path in official.glob("*/*") if (path / "images").is_dir())[:1]
    category = SHAPENET_SYNSETS.get(instance.parent.name, instance.parent.name)
    official_images = [np.asarray(Image.open(instance / "images" / f"viewpoint_{i}_offset_phi_0.png").convert("RGB"))
                       for i in range(48)]  # fmt: skip
    rows = [(f"official NUM\n{category} {instance.name[:6]}", official_images)]
    poses = look_at_directions(canonical_anchors(2), DEFAULT_RADIUS_M)
    from data_gen.render import BlenderRenderer  # bpy loads where rendering happens, not on import

    with BlenderRenderer(RenderSettings(resolution_px=64, samples=samples)) as renderer:
        ref = procedural_objects([category], instances_per_category=1)[0]
        for scale in (2.0, 1.0):
            renderer.load(dataclasses.replace(ref, scale=scale))
            images = to_uint8(renderer.render(poses).on_white)
            rows.append((f"quickstart {category}\nobjects.scale {scale:g}", list(images)))
    figure = new_figure(figsize=(1.3 * len(views) + 0.6, 1.45 * len(rows)))
    for row, (label, images) in enumerate(rows):
        mean = np.mean([coverage(image) for image in images])
        for column, view in enumerate(views):
            axes = figure.add_subplot(len(rows), len(views), row * len(views) + column + 1)
            axes.imshow(images[view])
            axes.set_xticks([])
            axes.set_yticks([])
            if column == 0:
                axes.set_ylabel(f"{label}\ncovers {100 * mean:.1f} %", fontsize=8)
            if row == 0:
                axes.set_title(f"view {view}", fontsize=8)
    figure.tight_layout()
    return figure, {label.replace("\n", " "): float(np.mean([coverage(image) for image in images]))
                    for label, images in rows}  # fmt: skip


def main(args: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="figure", required=True)
    gallery = commands.add_parser("gallery", help="every procedural category, a few instances each")
    gallery.add_argument("--out", type=Path, required=True, help="PNG to write")
    gallery.add_argument("--categories", nargs="*", default=list(CATEGORIES), help="categories (default: all)")
    gallery.add_argument("--instances", type=int, default=4, help="instances per category")
    gallery.add_argument("--resolution-px", type=int, default=128)
    gallery.add_argument("--samples", type=int, default=32)
    gallery.add_argument("--theta-deg", type=float, default=60.0, help="camera polar angle from +Z")
    gallery.add_argument("--phi-deg", type=float, default=300.0, help="camera azimuth")
    gallery.add_argument("--seed", type=int, default=0)
    umap = commands.add_parser("umap", help="one object's input, anchors and UMap")
    umap.add_argument("--out", type=Path, required=True, help="PNG to write")
    umap.add_argument("--category", default="chair")
    umap.add_argument("--instance", type=int, default=0)
    umap.add_argument("--view-index", type=int, default=9, help="input view (canonical nside-2 anchor)")
    umap.add_argument("--metric", default="psnr", choices=["psnr", "ssim", "mse"])
    umap.add_argument("--resolution-px", type=int, default=96)
    umap.add_argument("--samples", type=int, default=16)
    framing = commands.add_parser("framing", help="an official NUM object beside quickstart objects at scale 2 and 1")
    framing.add_argument("--out", type=Path, required=True, help="PNG to write")
    framing.add_argument("--official", type=Path, default=OFFICIAL_FIXTURE, help="a folder of the official NUM release")
    framing.add_argument("--views", type=int, nargs="*", default=[0, 9, 18, 27, 36, 45])
    framing.add_argument("--samples", type=int, default=16)
    options = parser.parse_args(args)
    options.out.parent.mkdir(parents=True, exist_ok=True)
    if options.figure == "gallery":
        sheet = render_gallery(options.categories, options.instances, options.resolution_px, options.samples,
                               options.theta_deg, options.phi_deg, options.seed)  # fmt: skip
        sheet.save(options.out)
    elif options.figure == "framing":
        figure, coverages = framing_figure(options.official, options.views, options.samples)
        figure.savefig(options.out, dpi=110)
        for label, value in coverages.items():
            print(f"{label}: covers {100 * value:.1f} % of the image (mean of 48 views)")
    else:
        figure = umap_figure(options.category, options.instance, options.view_index, options.metric,
                             options.resolution_px, options.samples)  # fmt: skip
        figure.savefig(options.out, dpi=110)
    print(f"wrote {options.out}")


if __name__ == "__main__":
    main()
