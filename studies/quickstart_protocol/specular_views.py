"""Why an evaluation view can score far below the others for every fit: view-dependent highlights.

For each bank, the 40 evaluation views are rendered again with Blender, once with the object's own
materials (checked against the bank's ground truth) and once with every material made matte
(metallic 0, roughness 1, specular 0). A field is fitted to the 40 views of each, and one more
with degree-1 spherical harmonics to the views with the own materials; each is scored at those
very views. A view whose score is low with the own materials and normal once matte shows what a
field with view-independent colour cannot fit, whatever views it is trained on.

    python studies/quickstart_protocol/specular_views.py --banks data/banks/quickstart-test/airplane__proc-0003
    python studies/quickstart_protocol/specular_views.py --banks data/banks/quickstart-val --out /tmp/specular_val.png

Prints, per bank, the mean and worst-view PSNR of each fit, and across views the Pearson r between
what the matte materials gain at a view and how far its own render is from the matte one; draws
studies/quickstart_protocol/figures/specular_views.png (the first bank's worst view, and the per-view PSNR of each fit).
"""

from __future__ import annotations

import argparse

import numpy as np
from hull_diagnosis import per_view_psnr, plot_per_view  # a sibling script: benchmarks/ is sys.path[0]

from data_gen.bank import read_data_config
from data_gen.plan import plan_chunks
from data_gen.settings import RenderSettings
from pun_lightning.avs.backbones import make_backbone
from pun_lightning.avs.environment import BankEnvironment
from pun_lightning.formats.banks import find_banks
from pun_lightning.plots import new_figure, save_figure


def make_matte() -> None:
    """Every Principled BSDF of the loaded scene: metallic 0, roughness 1, no specular layer."""
    import bpy

    for material in bpy.data.materials:
        for node in material.node_tree.nodes if material.node_tree is not None else []:
            if node.type == "BSDF_PRINCIPLED":
                node.inputs["Metallic"].default_value = 0.0
                node.inputs["Roughness"].default_value = 1.0
                for name in ("Specular IOR Level", "Specular"):  # Blender 4 / older
                    if name in node.inputs:
                        node.inputs[name].default_value = 0.0


def render_twice(env: BankEnvironment):
    """The evaluation views with the object's materials, and with them matte."""
    from data_gen.render import BlenderRenderer

    meta = env.bank.meta
    data = read_data_config(meta["data_config"])
    ref = next(ref for chunk in plan_chunks(data) for ref in chunk.refs if ref.name == meta["object"]["name"])
    views = env.eval_views()
    samples = meta.get("eval_samples")
    with BlenderRenderer(RenderSettings(**meta["render"])) as renderer:
        renderer.load(ref)
        own = renderer.render(views.c2w, seed=meta["seed"], samples=samples)
        make_matte()
        matte = renderer.render(views.c2w, seed=meta["seed"], samples=samples)
    drift = float(np.abs(own.on_white - views.on_white).max())
    if drift > 0.02:
        raise SystemExit(f"{env.bank.path}: the rerender differs from the bank's ground truth by {drift:.3f}")
    return own, matte


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--banks", nargs="+", required=True, help="banks, or folders of banks")
    parser.add_argument("--resolution", type=int, default=64)
    parser.add_argument("--out", default="studies/quickstart_protocol/figures/specular_views.png")
    options = parser.parse_args()
    grid = {"resolution": options.resolution, "hull_resolution": options.resolution}
    first = None
    for bank in [bank for root in options.banks for bank in find_banks(root)]:
        env = BankEnvironment(bank)
        own, matte = render_twice(env)
        fits = {"own materials": (own, {}), "own materials, SH degree 1": (own, {"sh_degree": 1}),
                "matte": (matte, {})}  # fmt: skip
        scores, renders = {}, {}
        for name, (views, settings) in fits.items():
            reconstruction = make_backbone("radiance-field", {**grid, **settings}, env.bank.meta["object_scale"])
            reconstruction = reconstruction.fit(views)
            scores[name] = per_view_psnr(reconstruction, views)
            renders[name] = reconstruction.render(views.c2w, views.intrinsics, *views.rgba.shape[1:3])
        worst = int(np.argmin(scores["own materials"]))
        print(f"{env.name}: the worst view with its own materials is {worst} "
              f"(elevation {np.degrees(np.arcsin(own.directions[worst, 2])):.0f}°)")  # fmt: skip
        for name, values in scores.items():
            print(f"  {name:28s} mean {values.mean():5.2f} dB, view {worst}: {values[worst]:5.2f} dB, "
                  f"lowest {values.min():5.2f} dB")  # fmt: skip
        gain = scores["matte"] - scores["own materials"]
        mask = own.rgba[..., 3] > 0.5
        distance = np.array([np.abs(own.on_white[i] - matte.on_white[i])[mask[i]].mean() for i in range(len(own))])
        print(f"  across the 40 views, Pearson r(matte gain, |own − matte| on the object) = "
              f"{np.corrcoef(gain, distance)[0, 1]:+.2f}")  # fmt: skip
        if first is None:
            first = env, own, matte, scores, renders, worst
    env, own, matte, scores, renders, worst = first
    figure = new_figure(figsize=(10, 5.2))
    panels = [(own.on_white[worst], "ground truth, own materials"),
              (renders["own materials"][worst], f"field, {scores['own materials'][worst]:.1f} dB"),
              (matte.on_white[worst], "ground truth, matte"),
              (renders["matte"][worst], f"field, {scores['matte'][worst]:.1f} dB")]  # fmt: skip
    for column, (image, title) in enumerate(panels):
        axes = figure.add_subplot(2, 4, column + 1)
        axes.imshow(np.clip(image, 0, 1))
        axes.set_title(title, fontsize=8)
        axes.axis("off")
    title = f"{env.name}: {options.resolution}³ fields trained on the 40 evaluation views"
    plot_per_view(figure.add_subplot(2, 1, 2), own.directions, scores, title, mark=worst)
    figure.tight_layout()
    print("written:", save_figure(figure, options.out))


if __name__ == "__main__":
    main()
