"""Input-pipeline throughput: samples/s of NUMDataModule's training loader vs decoding alone.

    python benchmarks/datamodule.py --root data/quickstart [--batches 30]

At the quickstart's 64 px (ViT-Ti, no resize) and at the paper's 224 px (ViT-S/16: resize 248, crop
224), with 0, 1 and 2 loader workers, two ways in one run:

- before: each worker decodes a sample and runs timm's PIL transform on it (the loader until
  2026-12-19, rebuilt here by swapping ``NUMDataModule.sample_decoder``);
- after: the workers only decode (uint8 pixels, collated) and the transform runs batched on the
  model's device in ``NUMDataModule.on_after_batch_transfer``. "loader" is what the workers feed a
  device; "+ transform here" adds that transform run on this machine's CPU, in the main process (the
  whole cost on a CPU-only machine, where the device is the CPU).

Each figure is given per worker and as a ratio to decoding the same samples (PNG + npy, no
transform) in one process. Targets (issue 30): at 224 px with 2 workers the loader ≥ 0.9× decoding
alone and ≥ 1.7× its 1-worker figure.
"""

from __future__ import annotations

import argparse
import io
import time

import numpy as np
import timm
import torch
import webdataset as wds
from PIL import Image
from timm.data import create_transform, resolve_data_config

from pun_lightning.formats.shards import IMAGE_KEY, umap_key
from pun_lightning.training import NUMDataModule
from pun_lightning.training.datamodule import SampleDecoder

SIZES = {
    "64 px (quickstart: ViT-Ti, no resize)": {"backbone": "vit_tiny_patch16_224", "image_size": 64},
    "224 px (paper: ViT-S/16, resize 248, crop 224)": {"backbone": "vit_small_patch16_224"},
}


class _PILDecoder(SampleDecoder):
    """The earlier per-sample stage: decode, then timm's PIL transform, in the worker."""

    def __init__(self, target_key: str, transform):
        super().__init__(target_key)
        self.transform = transform

    def __call__(self, sample):
        decoded = super().__call__(sample)
        decoded["image"] = self.transform(Image.fromarray(decoded["image"].permute(1, 2, 0).numpy(), "RGB"))
        return decoded


class _Before(NUMDataModule):
    """NUMDataModule with the earlier workers (``_PILDecoder``)."""

    def sample_decoder(self):
        config = resolve_data_config({}, pretrained_cfg=timm.get_pretrained_cfg(self.hparams.backbone).to_dict())
        if self.hparams.image_size is not None:
            size = self.hparams.image_size
            config.update(input_size=(3, size, size), crop_pct=1.0)
        transform = create_transform(**config, is_training=False)
        return _PILDecoder(umap_key(self.hparams.metric, self.hparams.nside), transform)


def _forever(loader):
    """Batches across epochs (an epoch is ``with_epoch`` batches long)."""
    while True:
        yield from loader


def _rate(data: NUMDataModule, batches: int, transform: bool, repeats: int) -> tuple[float, tuple[int, ...]]:
    """The best of ``repeats`` runs of ``batches`` batches (after the first batch of each: worker start-up);
    they cross epoch boundaries (each new epoch starts new workers), as training does."""
    best = 0.0
    for _ in range(repeats):
        loader = _forever(data.train_dataloader())
        next(loader)  # start-up (worker processes, first shards)
        start = time.perf_counter()
        for _ in range(batches):
            batch = next(loader)
            if transform:
                batch = data.on_after_batch_transfer(batch, 0)
        best = max(best, batches * data.hparams.batch_size / (time.perf_counter() - start))
    return best, tuple(batch["image"].shape[1:])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", default="data/quickstart", help="a NUM dataset folder")
    parser.add_argument("--batches", type=int, default=45, help="batches a run (the quickstart's epoch is 21)")
    parser.add_argument("--repeats", type=int, default=2, help="runs per figure; the best is given")
    parser.add_argument("--batch-size", type=int, default=32)
    args = parser.parse_args()

    reference = NUMDataModule(root=args.root, batch_size=args.batch_size, num_workers=0)
    count = args.batches * args.batch_size
    start = time.perf_counter()
    decoded = 0
    for sample in wds.WebDataset(reference.split_urls("train"), shardshuffle=False, repeat=True, empty_check=False):
        Image.open(io.BytesIO(sample[IMAGE_KEY])).convert("RGB").load()
        np.load(io.BytesIO(sample[umap_key("psnr", 2)]))
        decoded += 1
        if decoded >= count:
            break
    decode_rate = decoded / (time.perf_counter() - start)
    print(f"decoding alone (1 process): {decode_rate:,.0f} samples/s; torch threads {torch.get_num_threads()}")
    for size, kwargs in SIZES.items():
        print(f"\n{size}")
        for label, cls, transform in (
            ("before: PIL transform in the workers", _Before, False),
            ("after: loader (decoded pixels, what a device is fed)", NUMDataModule, False),
            ("after: loader + batched transform here (CPU)", NUMDataModule, True),
        ):
            rates = {}
            for workers in (0, 1, 2):
                data = cls(
                    root=args.root, batch_size=args.batch_size, num_workers=workers, shuffle_buffer=256, **kwargs
                )
                rates[workers], shape = _rate(data, args.batches, transform, args.repeats)
            cells = "; ".join(
                f"{w} workers {r:,.0f}/s ({r / decode_rate:.2f}×" + (f", {r / w:,.0f}/s per worker)" if w else ")")
                for w, r in rates.items()
            )
            print(f"  {label}, images {shape}: {cells}; 2 workers / 1 worker {rates[2] / rates[1]:.2f}×")


if __name__ == "__main__":
    main()
