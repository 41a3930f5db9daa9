"""The first thing to run on a machine with a GPU (a few minutes): what it found, how fast the paper's
settings run there, what the precision choice costs in UMap error, and the ``gpu`` tests.

    python benchmarks/gpu_first_run.py [--steps 300] [--skip-tests]

It prints, in order:

1. the machine: torch build, GPU, driver, memory, whether TF32 and bf16 are fast
   (``pun_lightning.devices.describe``);
2. UPNet at the paper's settings (ViT-S/16, 224 px, batch 32, AdamW 1e-4): steps/s at FP32, TF32
   (``float32_matmul_precision: high``, what configs/upnet_paper.yaml sets) and bf16-mixed (autocast),
   each from the same initial weights on the same batches of a learnable dataset (tests/conftest.py's
   writer: the PSNR map is a function of the image; targets standardised per anchor, as the quickstart
   trains, so that a short run learns); the validation RMSE and Pearson r each reaches
   after ``--steps`` steps, and their difference from FP32's (what the precision costs the UMaps);
3. seconds per radiance-field fit at the protocol's settings (configs/avs/quickstart_protocol.yaml,
   64 px) and the paper's (configs/avs/paper.yaml, 512 px), on CUDA, 20 views of an analytic object
   (a two-coloured sphere: no Blender needed);
4. ``python -m pytest -m gpu`` and its summary line.

On a machine where torch sees no GPU it prints one line saying why and exits 1.
"""

from __future__ import annotations

import argparse
import copy
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
import yaml

from pun_lightning.devices import describe

REPO = Path(__file__).resolve().parents[1]
#: (label, matmul precision, autocast dtype): the precisions compared, FP32 first (the reference).
PRECISIONS = (("FP32", "highest", None), ("TF32", "high", None), ("bf16-mixed", "highest", torch.bfloat16))


def _batches(root: Path, split: str, batch_size: int, device: torch.device) -> list[dict[str, torch.Tensor]]:
    """A split of the dataset at ``root`` as ViT-S inputs on the device (the datamodule's own transform)."""
    from pun_lightning.training import NUMDataModule

    data = NUMDataModule(str(root), backbone="vit_small_patch16_224", batch_size=batch_size, num_workers=0,
                         shuffle_buffer=64, seed=0)  # fmt: skip
    loader = data.train_dataloader() if split == "train" else data.val_dataloader()
    out = []
    for batch in loader:
        moved = {"image": batch["image"].to(device), "target": batch["target"].to(device)}
        out.append(data.on_after_batch_transfer(moved, 0))
    return out


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize()


def upnet_precisions(steps: int, device: torch.device) -> list[dict[str, float]]:
    """Steps/s and validation error of UPNet at each of ``PRECISIONS``, from the same start."""
    from pun_lightning.training import UPNet

    sys.path.insert(0, str(REPO / "tests"))
    from conftest import write_tiny_dataset  # the tests' learnable dataset, written with numpy

    folder = Path(tempfile.mkdtemp(prefix="gpu-first-run-"))
    root = write_tiny_dataset(folder / "data", {"train": 64, "val": 16, "test": 2, "heldout": 2}, views=8)
    train, val = _batches(root, "train", 32, device), _batches(root, "val", 64, device)
    torch.manual_seed(0)
    start = UPNet(backbone="vit_small_patch16_224", num_anchors=48, pretrained=False).to(device)
    targets = torch.cat([batch["target"] for batch in train])  # standardised targets: a short run learns
    start.target_mean.copy_(targets.mean(0))
    start.target_std.copy_(targets.std(0).clamp_min(1e-3))
    rows = []
    for label, matmul, dtype in PRECISIONS:
        torch.set_float32_matmul_precision(matmul)
        model = copy.deepcopy(start).train()
        optimizer = torch.optim.AdamW(model.parameters(), lr=1e-4, weight_decay=1e-4)
        timed_from = min(5, steps - 1)
        for step in range(steps):
            if step == timed_from:
                _sync(device)
                clock = time.perf_counter()
            batch = train[step % len(train)]
            with torch.autocast(device.type, dtype=dtype, enabled=dtype is not None):
                standardized = (batch["target"] - model.target_mean) / model.target_std
                loss = torch.nn.functional.mse_loss(model.net(batch["image"]).float(), standardized)
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
        _sync(device)
        rate = (steps - timed_from) / (time.perf_counter() - clock)
        model.eval()
        with torch.no_grad(), torch.autocast(device.type, dtype=dtype, enabled=dtype is not None):
            predicted = torch.cat([model(batch["image"]).float() for batch in val])
        target = torch.cat([batch["target"] for batch in val])
        rmse = float(torch.sqrt(torch.mean((predicted - target) ** 2)))
        pearson = float(torch.corrcoef(torch.stack([predicted.reshape(-1), target.reshape(-1)]))[0, 1])
        rows.append({"precision": label, "steps_per_s": rate, "val_rmse": rmse, "val_pearson": pearson})
    torch.set_float32_matmul_precision("highest")
    return rows


def sphere_views(count: int, size: int, radius_m: float = 2.732, fov_deg: float = 30.0):
    """``count`` views of a sphere of radius 0.6 whose two hemispheres have two colours (``Views``)."""
    from pun_lightning.geometry import camera_rays, fibonacci_sphere, intrinsics, look_at_directions
    from pun_lightning.views import Views

    poses, k = look_at_directions(fibonacci_sphere(count), radius_m), intrinsics(fov_deg, size)
    rgba = np.zeros((count, size, size, 4), np.float32)
    depth = np.full((count, size, size), np.inf, np.float32)
    for index, c2w in enumerate(poses):
        origins, directions = camera_rays(c2w, k, size, size)
        b = np.einsum("ij,ij->i", origins, directions)
        disc = b**2 - (np.einsum("ij,ij->i", origins, origins) - 0.36)
        hit = disc > 0
        t = -b - np.sqrt(np.where(hit, disc, 0.0))
        points = origins + t[:, None] * directions
        colour = np.where(points[:, 2:3] > 0, [0.9, 0.4, 0.1], [0.1, 0.5, 0.9]) * (0.6 + 0.4 * np.abs(points[:, :1]))
        rgba[index].reshape(-1, 4)[hit] = np.concatenate([colour[hit], np.ones((hit.sum(), 1))], axis=1)
        forward = -c2w[:3, 2]
        depth[index].reshape(-1)[hit] = (t[:, None] * directions @ forward)[hit]
    return Views(poses, rgba, depth, k)


def field_fits(device: torch.device, **overrides) -> list[dict[str, float]]:
    """Seconds per radiance-field fit at the protocol's and the paper's settings (with ``overrides``), on
    ``device``."""
    from pun_lightning.avs.radiance_field import RadianceFieldBackbone, RadianceFieldConfig
    from pun_lightning.settings import from_mapping

    rows, warm = [], False
    for label, config_path, size in (("protocol (quickstart_protocol.yaml)", "quickstart_protocol.yaml", 64),
                                     ("paper (paper.yaml)", "paper.yaml", 512)):  # fmt: skip
        settings = yaml.safe_load((REPO / "configs" / "avs" / config_path).read_text()).get("radiance_field") or {}
        config = from_mapping(RadianceFieldConfig, {**settings, **overrides, "device": str(device)}, "radiance_field")
        views = sphere_views(20, size)
        if not warm:  # the first fit loads the kernels and fills the allocator's cache: untimed
            RadianceFieldBackbone(config).fit(views)
            warm = True
        _sync(device)
        clock = time.perf_counter()
        field = RadianceFieldBackbone(config).fit(views)
        _sync(device)
        rows.append({"settings": label, "px": size, "steps": field.steps, "fit_s": time.perf_counter() - clock})
    return rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=300, help="UPNet steps per precision")
    parser.add_argument("--skip-tests", action="store_true", help="do not run pytest -m gpu")
    options = parser.parse_args()
    facts = describe()
    if facts["problem"] is not None:
        print(f"gpu_first_run: no CUDA device here: {facts['problem']}", file=sys.stderr)
        return 1
    device = torch.device("cuda")
    print("machine: " + ", ".join(f"{key} {value}" for key, value in facts.items() if key != "problem"))
    print(f"\nUPNet, ViT-S/16 at 224 px, batch 32, {options.steps} steps from the same start:")
    print("| precision | steps/s | × FP32 | val RMSE (dB) | Δ vs FP32 | val Pearson | Δ vs FP32 |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    rows = upnet_precisions(options.steps, device)
    base = rows[0]
    for row in rows:
        print(f"| {row['precision']} | {row['steps_per_s']:.2f} | {row['steps_per_s'] / base['steps_per_s']:.2f} | "
              f"{row['val_rmse']:.3f} | {row['val_rmse'] - base['val_rmse']:+.3f} | {row['val_pearson']:.3f} | "
              f"{row['val_pearson'] - base['val_pearson']:+.3f} |")  # fmt: skip
    print("\nradiance field on CUDA, 20 views of an analytic sphere:")
    print("| settings | px | steps | fit s |")
    print("|---|---:|---:|---:|")
    for row in field_fits(device):
        print(f"| {row['settings']} | {row['px']} | {row['steps']} | {row['fit_s']:.1f} |")
    if options.skip_tests:
        return 0
    print("\npython -m pytest -m gpu:", flush=True)
    result = subprocess.run([sys.executable, "-m", "pytest", "-m", "gpu", "-q", "-p", "no:cacheprovider"], cwd=REPO)
    return result.returncode


if __name__ == "__main__":
    raise SystemExit(main())
