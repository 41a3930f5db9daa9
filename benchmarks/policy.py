"""One PUN policy step, vectorised vs a straightforward per-candidate Python loop; and a 20-view selection.

    python benchmarks/policy.py [--device cpu] [--model-steps 20]

1. One step with 20 past maps × 512 candidates × 48 anchors (filter ``small``, aggregation ``all``):
   ``pun_lightning.avs.policy.select`` against ``loop_step`` below, which computes the same result
   candidate by candidate and map by map in plain Python and numpy. Prints both times, the ratio
   (target ≥ 100×, ≤ 5 ms) and checks that both choose the same candidate. The vectorised step is
   timed as ``PUNSelector`` calls it, with the past views' anchors kept from earlier steps, and also
   computing them.
2. Selecting 20 views with ViT-S/16 at 224 px (random weights: the cost does not depend on them) from
   a view bank made here with numpy (no Blender): prints the time per selection and its parts
   (target ≤ 3 s on the CPU; the best and the median of 3 runs), and, on the CPU, the floor that the
   forward passes alone set: their FLOPs at the float32 matmul rate measured here.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
import torch

from pun_lightning.avs.policy import PolicyConfig, select
from pun_lightning.geometry import fibonacci_sphere, sample_area_uniform, view_anchors


def loop_step(past: np.ndarray, umaps: np.ndarray, candidates: np.ndarray, config: PolicyConfig) -> int:
    """The same step, one candidate and one past map at a time (the baseline)."""
    anchors = view_anchors(past, 2)
    radius = math.radians(config.radius_deg)
    values = np.zeros((len(past), len(candidates)))
    for t in range(len(past)):
        for c, candidate in enumerate(candidates):
            angles = [math.acos(max(-1.0, min(1.0, float(candidate @ a)))) for a in anchors[t]]
            near = [i for i, angle in enumerate(angles) if angle <= radius] or [int(np.argmin(angles))]
            weights = [math.exp(-angles[i]) for i in near]
            values[t, c] = sum(w * umaps[t, i] for w, i in zip(weights, near, strict=True)) / sum(weights)
    keep = []
    for c in range(len(candidates)):
        dropped = False
        for t in range(len(past)):  # PSNR: low = uncertain; drop the top tenth of each map's normalised range
            low, high = values[t].min(), values[t].max()
            if (values[t, c] - low) / max(high - low, 1e-12) >= 1 - config.threshold:
                dropped = True
        keep.append(not dropped)
    best, best_score = -1, -math.inf
    for c in range(len(candidates)):
        if keep[c]:
            score = -float(np.prod(values[:, c]))
            if score > best_score:
                best, best_score = c, score
    return best


def time_policy_step(device: str, repeats: int = 100) -> None:
    rng = np.random.default_rng(0)
    past = sample_area_uniform(20, rng)
    umaps = rng.uniform(15.0, 35.0, (20, 48))
    candidates = sample_area_uniform(512, rng)
    config = PolicyConfig()
    tensor = torch.as_tensor(umaps, device=device)
    anchors = view_anchors(past, 2)

    def timed(**kwargs) -> tuple[float, int]:
        select(past, tensor, candidates, config, **kwargs)  # warm-up
        clock = time.perf_counter()
        for _ in range(repeats):
            step = select(past, tensor, candidates, config, **kwargs)
        if device.startswith("cuda"):
            torch.cuda.synchronize()
        return (time.perf_counter() - clock) / repeats, step.index

    vectorised, index = timed(past_anchors=anchors)
    from_scratch, _ = timed()
    clock = time.perf_counter()
    baseline_index = loop_step(past, umaps, candidates, config)
    baseline = time.perf_counter() - clock
    print(f"policy step, 20 past maps × 512 candidates × 48 anchors on {device}:")
    print(
        f"  vectorised {vectorised * 1e3:.2f} ms ({from_scratch * 1e3:.2f} ms computing the anchors too), "
        f"Python loop {baseline * 1e3:.0f} ms, ratio {baseline / vectorised:.0f}× (target ≥ 100×, ≤ 5 ms); "
        f"same choice: {index == baseline_index}"
    )


def synthetic_bank(views: int = 1024, size: int = 224):
    """A numpy-made bank environment: a shaded sphere seen from Fibonacci directions (no Blender)."""
    from pun_lightning.avs.environment import BankEnvironment
    from pun_lightning.formats.banks import ViewBank
    from pun_lightning.geometry import intrinsics, look_at_directions
    from pun_lightning.views import Views

    c2w = look_at_directions(fibonacci_sphere(views))
    rgba = np.zeros((views, size, size, 4), np.float32)
    yy, xx = np.mgrid[0:size, 0:size]
    disc = ((xx - size / 2) ** 2 + (yy - size / 2) ** 2) < (size / 4) ** 2
    rgba[:, disc] = (0.6, 0.4, 0.3, 1.0)
    depth = np.where(disc, 2.5, np.inf).astype(np.float32)[None].repeat(views, 0)
    k = intrinsics(30.0, size)
    meta = {"object": {"name": "synthetic/sphere"}, "radius_m": 2.732}
    eval_views = Views(c2w[:40], rgba[:40], depth[:40], k)
    bank = ViewBank(None, meta, Views(c2w, rgba, depth, k), eval_views, np.zeros((3, 3)), np.array([[0, 1, 2]]))
    return BankEnvironment(bank)


def time_selection(device: str, steps: int, repeats: int = 3) -> None:
    from pun_lightning.avs.rollout import rollout
    from pun_lightning.avs.selectors import ModelUMaps, PUNSelector
    from pun_lightning.training import NUMDataModule, UPNet

    model = UPNet("vit_small_patch16_224", num_anchors=48).to(device).eval()
    transform = NUMDataModule(backbone="vit_small_patch16_224").input_transform()
    env = synthetic_bank()
    print(
        f"select {steps} views with ViT-S/16 at 224 px from a 1,024-view bank on {device} "
        f"({torch.get_num_threads()} threads), best of {repeats} runs (target ≤ 3 s):"
    )
    results = {}
    for fuse in (False, True) if device == "cpu" else (False,):
        umaps = ModelUMaps(model, transform, fuse_cpu=fuse)
        rollout(env, PUNSelector("pun", umaps, PolicyConfig()), 2, 0)  # warm-up (and the fused trace)
        runs = []
        for _ in range(repeats):  # the best of a few runs: a shared machine's noise only ever adds time
            clock = time.perf_counter()
            log, _ = rollout(env, PUNSelector("pun", umaps, PolicyConfig()), steps, 0)
            runs.append((time.perf_counter() - clock, log))
        total, log = min(runs, key=lambda run: run[0])
        median = float(np.median([run[0] for run in runs]))
        results[fuse] = (total, log)
        t = log.timings
        label = "oneDNN-fused TorchScript (fuse_cpu=True)" if fuse else "eager PyTorch (the default)"
        print(f"  {label}: {total:.2f} s (median {median:.2f} s): inference {t['inference_s']:.2f} s for "
              f"{steps - 1} UMaps, policy {t['select_s']:.2f} s, bank look-ups {t['render_s']:.3f} s")  # fmt: skip
    if True in results:
        (eager, eager_log), (fused, fused_log) = results[False], results[True]
        same = bool(np.array_equal(eager_log.c2w, fused_log.c2w))
        print(f"  fused / eager: {fused / eager:.2f}×; same views chosen: {same}")
    if device == "cpu":
        flops = forward_flops(model)
        peak = matmul_flops_per_s()
        floor = (steps - 1) * flops / peak
        print(f"  floor: {steps - 1} forward passes × {flops / 1e9:.1f} GFLOP at this CPU's float32 matmul rate "
              f"({peak / 1e9:.0f} GFLOP/s on a ViT-S MLP-sized product) = {floor:.2f} s")  # fmt: skip


def forward_flops(model: torch.nn.Module, size: int = 224) -> float:
    """Floating-point operations of one forward pass (torch's FLOP counter)."""
    from torch.utils.flop_counter import FlopCounterMode

    counter = FlopCounterMode(display=False)
    with counter, torch.no_grad():
        model(torch.zeros(1, 3, size, size))
    return float(counter.get_total_flops())


def matmul_flops_per_s(repeats: int = 50) -> float:
    """The CPU's float32 rate on a (197 × 384) · (384 × 1536) product, ViT-S/16's MLP shape."""
    a, b = torch.randn(197, 384), torch.randn(384, 1536)
    a @ b
    clock = time.perf_counter()
    for _ in range(repeats):
        a @ b
    return 2 * 197 * 384 * 1536 * repeats / (time.perf_counter() - clock)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--model-steps", type=int, default=20)
    args = parser.parse_args()
    time_policy_step(args.device)
    time_selection(args.device, args.model_steps)


if __name__ == "__main__":
    main()
