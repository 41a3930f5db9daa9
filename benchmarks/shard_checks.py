"""The cost of checking shards at first read (``data.check``) against one pass of decoding them.

    python benchmarks/shard_checks.py                      # 200 MB of synthetic shards in a temporary folder
    python benchmarks/shard_checks.py --root data/quickstart

Prints, for every shard of the dataset: the seconds of ``data.check: size`` and ``data.check: full``
(size and SHA-256) as NUMDataModule runs them the first time a process reads a shard, the SHA-256
throughput, and each check's ratio to decoding the same shards once (PNG + npy, no transform) in the
same process. The counting of samples per shard (an epoch must read what the manifest lists) is
timed as the ratio of decoding with and without that stage.
"""

from __future__ import annotations

import argparse
import io
import json
import tempfile
import time
from pathlib import Path

import numpy as np
import webdataset as wds
from PIL import Image

from data_gen.shards import ShardWriter, write_manifest
from pun_lightning.formats import shards
from pun_lightning.training import NUMDataModule


def synthetic_dataset(root: Path, megabytes: int, size: int = 128) -> Path:
    """Noise images (incompressible PNGs, about 50 kB at 128 px) with PSNR UMaps, in train shards of 64 samples."""
    rng = np.random.default_rng(0)
    sample_bytes = size * size * 3 + 48 * 4 + 2000
    samples, sidecars, index = megabytes * 1_000_000 // sample_bytes, [], 0
    while index < samples:
        writer = ShardWriter(root, "train", len(sidecars))
        for _ in range(min(64, samples - index)):
            writer.write({
                "__key__": shards.sample_key("noise", f"i{index // 8}", index % 8),
                shards.IMAGE_KEY: shards.encode_png(rng.random((size, size, 3))),
                shards.POSE_KEY: shards.encode_npy(np.eye(4)),
                shards.INTRINSICS_KEY: shards.encode_npy(np.eye(3)),
                shards.META_KEY: json.dumps({"view_index": index % 8, "category": "noise",
                                             "instance_id": f"i{index // 8}", "frame": "z_up"}).encode(),
                shards.umap_key("psnr", 2): shards.encode_npy(rng.random(48).astype(np.float32)),
            })  # fmt: skip
            index += 1
        writer.add_object(f"noise/{len(sidecars)}")
        sidecars.append(writer.finish(metrics=["psnr"], lpips_unavailable_reason="benchmark data"))
    header = {"config": {"benchmark": True}, "frame": "z_up", "image_size_px": size, "nsides": [2],
              "views_per_object": 8}  # fmt: skip
    write_manifest(root, header, sidecars)
    return root


def _decode_all(urls: list[str], stage=None) -> tuple[int, float]:
    dataset = wds.WebDataset(urls, shardshuffle=False, empty_check=False)
    if stage is not None:
        dataset = dataset.compose(stage)
    start, count = time.perf_counter(), 0
    for sample in dataset:
        Image.open(io.BytesIO(sample[shards.IMAGE_KEY])).convert("RGB").load()
        np.load(io.BytesIO(sample[shards.umap_key("psnr", 2)]))
        count += 1
    return count, time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", help="a NUM dataset folder (default: synthetic shards)")
    parser.add_argument("--synthetic-mb", type=int, default=200, help="size of the synthetic dataset")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as scratch:
        root = Path(args.root) if args.root else synthetic_dataset(Path(scratch), args.synthetic_mb)
        splits = list(shards.read_manifest(root)["splits"])
        seconds = {}
        for check in ("size", "full"):
            data = NUMDataModule(root=str(root), check=check, num_workers=0)
            start = time.perf_counter()
            urls = [url for split in splits for url in data.split_urls(split)]
            seconds[check] = time.perf_counter() - start
        total_mb = sum(Path(url).stat().st_size for url in urls) / 1e6
        count, decode = _decode_all(urls)
        _, counted = _decode_all(urls, data.counted_shards(urls, repeat=False))
        print(f"{root}: {len(urls)} shards, {total_mb:,.0f} MB, {count} samples")
        print(f"decoding once (PNG + npy, 1 process): {decode:.2f} s")
        for check in ("size", "full"):
            print(f"data.check={check}: {seconds[check]:.3f} s at first read, {seconds[check] / decode:.1%} of one "
                  "decoding pass")  # fmt: skip
        print(
            f"SHA-256: {total_mb / max(seconds['full'] - seconds['size'], 1e-9):,.0f} MB/s "
            f"({(seconds['full'] - seconds['size']) / total_mb * 1000:.2f} s per GB)"
        )
        print(f"decoding with the per-shard sample count: {counted / decode:.3f}× the time without it")


if __name__ == "__main__":
    main()
