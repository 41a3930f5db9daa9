"""The training images' noise floor per second of rendering: Cycles samples, its denoiser, adaptive sampling.

    python benchmarks/clean_renders.py [--objects 6] [--poses 10] [--reference 256]

The views a reconstruction trains on are rendered like UPNet's inputs (the quickstart: 4 samples, no
denoiser), and their noise caps what a perfect reconstruction scores. For the first validation objects
of the quickstart data config, ``--poses`` of the 40 evaluation poses are rendered under each option
below and compared, on white, with a ``--reference``-sample render of the same pose under another
sampling seed (an independent one: Cycles' sample sequence starts alike under one seed, so a reference
with the same seed shares the first samples' noise and flatters the floor; the last column shows by
how much). Printed per option: the noise floor (mean PSNR over objects and poses, and the worst
object), seconds per 64 px frame measured in this process, and the ratio to today's 4 samples.
The issue's bar is a floor of at least 40 dB.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np

from data_gen.bank import read_data_config
from data_gen.plan import plan_chunks
from data_gen.render import BlenderRenderer
from pun_lightning.geometry import eval_c2w

REPO = Path(__file__).resolve().parents[1]
#: (label, samples, denoise, adaptive threshold or None): today's setting first (the baseline).
OPTIONS = (
    ("4 samples (today)", 4, False, None),
    ("16 samples", 16, False, None),
    ("24 samples", 24, False, None),
    ("32 samples", 32, False, None),
    ("64 samples", 64, False, None),
    ("4 samples + OIDN", 4, True, None),
    ("8 samples + OIDN", 8, True, None),
    ("16 samples + OIDN", 16, True, None),
    ("adaptive ≤64, threshold 0.01", 64, False, 0.01),
    ("adaptive ≤128, threshold 0.005", 128, False, 0.005),
)


def _psnr(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per-view PSNR of (N, H, W, 3) images in [0, 1]."""
    return -10 * np.log10(np.maximum(((a - b) ** 2).reshape(len(a), -1).mean(axis=1), 1e-12))


def _renders(settings, refs, poses, seed: int, adaptive: float | None) -> tuple[dict[str, np.ndarray], float]:
    """Each object's renders on white under ``settings``, and the seconds per frame."""
    renderer = BlenderRenderer(settings)
    if adaptive is not None:  # before the first render: persistent data keeps what the first sync saw
        renderer.scene.cycles.use_adaptive_sampling = True
        renderer.scene.cycles.adaptive_threshold = adaptive
        renderer.scene.cycles.adaptive_min_samples = 4
    images, seconds = {}, 0.0
    try:
        for ref in refs:
            renderer.load(ref)
            renderer.render(poses[:1], seed=seed)  # the object's first sync: not a frame's cost
            clock = time.perf_counter()
            images[ref.name] = renderer.render(poses, seed=seed).on_white
            seconds += time.perf_counter() - clock
    finally:
        renderer.close()
    return images, seconds / (len(refs) * len(poses))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", type=int, default=6, help="validation objects, in the split's order")
    parser.add_argument("--poses", type=int, default=10, help="evaluation poses per object (every 40/N-th)")
    parser.add_argument("--reference", type=int, default=256, help="samples of the reference render")
    parser.add_argument("--data-config", default=str(REPO / "configs" / "data" / "quickstart.yaml"))
    args = parser.parse_args()

    data = read_data_config(args.data_config)
    refs = sorted((ref for chunk in plan_chunks(data) if chunk.split == "val" for ref in chunk.refs),
                  key=lambda ref: ref.name)[: args.objects]  # fmt: skip
    poses = eval_c2w(data.radius_m)[:: max(1, 40 // args.poses)][: args.poses]
    base = dataclasses.replace(data.render, denoise=False)
    reference, _ = _renders(dataclasses.replace(base, samples=args.reference), refs, poses, seed=7, adaptive=None)
    same_seed, _ = _renders(dataclasses.replace(base, samples=args.reference), refs, poses, seed=0, adaptive=None)
    print(f"{data.render.resolution_px} px, {len(refs)} validation objects × {len(poses)} evaluation poses, "
          f"on white, against {args.reference} samples at another seed:")  # fmt: skip
    print("| option | noise floor (dB) | worst object | s / frame | × today | floor against a same-seed reference |")
    print("|---|---:|---:|---:|---:|---:|")
    today = None
    for label, samples, denoise, adaptive in OPTIONS:
        settings = dataclasses.replace(base, samples=samples, denoise=denoise)
        images, per_frame = _renders(settings, refs, poses, seed=0, adaptive=adaptive)
        floors = {name: float(_psnr(images[name], reference[name]).mean()) for name in images}
        flattered = float(np.mean([_psnr(images[name], same_seed[name]).mean() for name in images]))
        today = today or per_frame
        print(f"| {label} | {np.mean(list(floors.values())):.2f} | {min(floors.values()):.2f} | {per_frame:.3f} | "
              f"{per_frame / today:.2f} | {flattered:.2f} |", flush=True)  # fmt: skip
    print(
        f"(the reference's own floor, {args.reference} samples at seed 0 against seed 7: "
        f"{np.mean([_psnr(same_seed[name], reference[name]).mean() for name in reference]):.2f} dB)"
    )


if __name__ == "__main__":
    main()
