"""The radiance-field backbone's cost: one 20-view fit, rendering the 40 evaluation views, and a
training step against the bare ``grid_sample`` of the same samples.

    python benchmarks/reconstruction.py [--bank data/banks/quickstart-val/<object>] [--device cpu]

Needs a view bank (``python -m data_gen bank --config configs/bank/quickstart.yaml`` makes the
quickstart's; default: the first bank there). Prints, with the default ``RadianceFieldConfig``:

1. the seconds of one fit from scratch on 20 uniform views (target ≤ 60 s at 64 px on 2 CPU cores)
   and of rendering the 40 evaluation views (target ≤ 10 s), with the PSNR reached;
2. steps per second at the final resolution, and the ratio of one training step to the bare
   trilinear ``grid_sample`` forward + backward of the same number of samples on the same grid
   (the floor of a step on this machine: the rest is sampling, compositing and Adam).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch
import torch.nn.functional as F

from pun_lightning.avs.environment import BankEnvironment
from pun_lightning.avs.radiance_field import RadianceFieldBackbone, training_pixels, with_spans
from pun_lightning.formats.banks import find_banks
from pun_lightning.geometry import fibonacci_sphere
from pun_lightning.metrics import ImageMetrics


def _timed(function, repeats: int = 1) -> float:
    if torch.cuda.is_available():
        torch.cuda.synchronize()
    start = time.perf_counter()
    for _ in range(repeats):
        function()
    if torch.cuda.is_available():
        torch.cuda.synchronize()
    return (time.perf_counter() - start) / repeats


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bank", type=Path, default=None, help="a view bank (default: the first quickstart bank)")
    parser.add_argument("--device", default="cpu")
    args = parser.parse_args()
    bank = args.bank or find_banks(Path("data/banks/quickstart-val"))[0]
    env = BankEnvironment(bank)
    backbone = RadianceFieldBackbone(device=args.device)
    views, eval_views = env.observe(fibonacci_sphere(20)), env.eval_views()
    print(f"{env.name}, {views.resolution_px} px, {torch.get_num_threads()} threads, {args.device}")

    field = None

    def fit():
        nonlocal field
        field = backbone.fit(views)

    fit_s = _timed(fit)
    images = []
    render_s = _timed(lambda: images.append(field.render(eval_views.c2w, eval_views.intrinsics,
                                                         *eval_views.rgba.shape[1:3])))  # fmt: skip
    psnr = ImageMetrics()(torch.from_numpy(images[0]), torch.from_numpy(eval_views.on_white))["psnr"].mean()
    print(f"fit from scratch, 20 views, {backbone.config.iterations} steps: {fit_s:.1f} s (target ≤ 60 s)")
    print(f"render 40 evaluation views: {render_s:.2f} s (target ≤ 10 s); PSNR {float(psnr):.2f} dB")

    # One step at the final resolution against the bare grid_sample of its samples.
    pixels = with_spans(field, training_pixels(views, field.device))
    generator = torch.Generator(device=field.device).manual_seed(0)
    batch = torch.randint(0, len(pixels["rgb"]), (backbone.config.rays_per_step,), generator=generator,
                          device=field.device)  # fmt: skip
    origins, directions = pixels["origins"][batch], pixels["directions"][batch]
    spans = (pixels["near"][batch], pixels["far"][batch])
    grid = field.grid.clone().requires_grad_(True)
    field.grid = grid
    optimizer = torch.optim.Adam([grid], lr=backbone.config.lr)

    def step():
        out = field.render_rays(origins, directions, generator, spans=spans)
        loss = (out["rgb"] - pixels["rgb"][batch]).square().mean()
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()

    samples = len(field.samples(origins, directions, generator, spans)[1])
    points = (torch.rand((1, samples, 1, 1, 3), device=field.device) * 2 - 1) * 0.5

    def bare():
        F.grid_sample(grid, points, mode="bilinear", align_corners=True).sum().backward()

    step(), bare()  # warm-up
    step_s, bare_s = _timed(step, 10), _timed(bare, 10)
    print(f"training step: {step_s * 1e3:.0f} ms, {1 / step_s:.1f} steps/s ({samples} samples of "
          f"{backbone.config.rays_per_step} rays); bare grid_sample forward + backward of the same samples: "
          f"{bare_s * 1e3:.0f} ms; step / floor = {step_s / bare_s:.2f}")  # fmt: skip


if __name__ == "__main__":
    main()
