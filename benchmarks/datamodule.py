"""Input-pipeline throughput: samples/s of NUMDataModule's training loader vs decoding alone.

    python benchmarks/datamodule.py --root data/quickstart [--batches 30]

At 224 px (the paper's ViT-S/16 transform: resize 248, crop 224), with 0, 1 and 2 loader workers,
and the ratio to decoding the same samples (PNG + npy, no transform) in one process.
Target: ≥ 1,000 samples/s with 2 workers.
"""

from __future__ import annotations

import argparse
import io
import time

import numpy as np
import webdataset as wds
from PIL import Image

from pun_lightning.formats.shards import IMAGE_KEY, umap_key
from pun_lightning.training import NUMDataModule


def _forever(loader):
    """Batches across epochs (an epoch is ``with_epoch`` batches long)."""
    while True:
        yield from loader


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", default="data/quickstart", help="a NUM dataset folder")
    parser.add_argument("--batches", type=int, default=30)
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
    print(f"decoding alone (1 process): {decode_rate:,.0f} samples/s")
    for workers in (0, 1, 2):
        data = NUMDataModule(root=args.root, batch_size=args.batch_size, num_workers=workers, shuffle_buffer=256)
        loader = _forever(data.train_dataloader())
        next(loader)  # start-up (worker processes, first shards)
        start = time.perf_counter()
        for _ in range(args.batches):
            batch = next(loader)
        rate = args.batches * args.batch_size / (time.perf_counter() - start)
        shape = tuple(batch["image"].shape[1:])
        print(f"loader, {workers} workers, images {shape}: {rate:,.0f} samples/s ({rate / decode_rate:.2f}× decoding)")


if __name__ == "__main__":
    main()
