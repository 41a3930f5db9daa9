"""``NUMDataModule``: WebDataset shards of (image, UMap) pairs, streamed into UPNet.

Shard lists come from the dataset's ``manifest.json`` (format: ``pun_lightning.formats.shards``):
``train``, ``val``, ``test`` and ``heldout`` (novel categories). One target: a metric (psnr, ssim,
mse, lpips) at one anchor count (nside). The loader workers only decode: each sample's ``image`` is
the stored ``input.png`` as (3, H, W) uint8, collated into batches. The image transform of the
backbone's timm data config (for the paper's ViT-S/16: bicubic resize to 248, centre crop 224, mean =
std = 0.5; or an explicit ``image_size`` for small CPU models) runs batched on the model's device in
``on_after_batch_transfer`` (``input_transform``, a ``pun_lightning.views.InputTransform``), in every
stage: fit, validate, test and predict.

Distributed: for training each rank reads a disjoint set of shards (``split_by_node``) and each
loader worker a disjoint part of those (``split_by_worker``); the streams repeat, in an order drawn
afresh for every epoch (``pun_lightning.training.order``), and ``with_epoch`` fixes the number of
batches per rank, so every
rank runs the same number of steps even when shard sizes differ. Evaluation splits are read once, in
order, in full by every rank (see ``_eval_loader``). Every loader has a length, its number of batches
from the manifest's sample counts (``eval_batches`` for the evaluation splits), so Lightning's progress
bars show ``n/N`` and the time left.
"""

from __future__ import annotations

import io
import json
import math
import os
from pathlib import Path
from typing import Any, Literal

import lightning.pytorch as pl
import numpy as np
import torch
import webdataset as wds
from PIL import Image

from pun_lightning.formats.shards import (
    IMAGE_KEY,
    MANIFEST_FILE,
    META_KEY,
    POSE_KEY,
    DatasetError,
    check_shard,
    decode_npy,
    decode_umap,
    object_key,
    object_of_sample_key,
    read_manifest,
    umap_key,
)
from pun_lightning.geometry import num_anchors
from pun_lightning.metrics import check_metric
from pun_lightning.training.order import EpochLoader, EpochOrder, EpochShards, EpochShuffle
from pun_lightning.views import InputTransform, channels_first, image_pixels, upnet_image

EVAL_SPLITS = ("val", "test", "heldout")


def decode_image(data: bytes) -> np.ndarray:
    """The bytes of an ``input.png`` member → (H, W, 3) uint8, UPNet's image (``pun_lightning.views``)."""
    return np.asarray(Image.open(io.BytesIO(data)).convert("RGB"))


def _where(sample: dict[str, Any]) -> str:
    return f"{sample.get('__url__', '<unknown shard>')} sample {sample.get('__key__')}"


def _decode(sample: dict[str, bytes], target_key: str, length: int) -> dict[str, Any]:
    target = decode_umap(sample[target_key], _where(sample), target_key, length)
    try:
        pixels = decode_image(sample[IMAGE_KEY])
    except (OSError, ValueError, KeyError) as error:
        raise DatasetError(f"{_where(sample)}: key {IMAGE_KEY!r} is not a readable PNG ({error!r})") from error
    return {
        "image": channels_first(pixels),  # uint8; NUMDataModule.on_after_batch_transfer transforms it
        "target": torch.from_numpy(target),
        "pose": torch.from_numpy(decode_npy(sample[POSE_KEY])),
        "key": sample["__key__"],
        "category": json.loads(sample[META_KEY])["category"],
    }


class SampleDecoder:
    """Picklable decoding stage (loader workers are separate processes): ``target_key``'s UMap, checked
    to hold ``length`` finite float values (``decode_umap``), and the image."""

    def __init__(self, target_key: str, length: int):
        self.target_key, self.length = target_key, length

    def __call__(self, sample):
        if self.target_key not in sample:
            raise DatasetError(f"{_where(sample)}: key {self.target_key!r} missing")
        return _decode(sample, self.target_key, self.length)


IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")


def read_image(path: str | Path) -> np.ndarray:
    """An image file → (H, W, 3) uint8 RGB as UPNet reads it, whatever its mode and bit depth.

    Alpha (RGBA, LA, PA, P with transparency) is composited on white as renders are (``upnet_image``);
    16- and 32-bit greyscale are scaled by their full range (not clipped to white); CMYK and the rest
    go through PIL's conversion to RGB. An unreadable file is a ``DatasetError`` naming it.
    """
    try:
        image = Image.open(path)
        image.load()
    except (OSError, ValueError, Image.DecompressionBombError) as error:  # a header claiming a huge image
        raise DatasetError(f"{path}: not a readable image ({error})") from None
    pixels = image_pixels(image)
    if pixels.shape[-1] == 4:  # composited on white as renders are
        return upnet_image(pixels.astype(np.float32) / 255.0)
    return pixels


def image_paths(folder: Path) -> list[Path]:
    """The PNG/JPEG files of a folder, sorted; a ``DatasetError`` when two share a stem (their rows would
    share a key) or there are none."""
    paths = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES and p.is_file())
    if not paths:
        raise DatasetError(f"data.predict_source: {folder} has no .png/.jpg images")
    stems: dict[str, list[str]] = {}
    for path in paths:
        stems.setdefault(path.stem, []).append(path.name)
    repeated = [names for names in stems.values() if len(names) > 1]
    if repeated:
        raise DatasetError(f"data.predict_source: {folder} has images that share a name, so their predictions "
                           f"would share a key: {repeated}; rename or remove one of each")  # fmt: skip
    return paths


class _ImageFolder(torch.utils.data.Dataset):
    """Images for prediction (``read_image``), keyed by file stem. Their sizes may differ, so that they
    cannot be collated as pixels: each is transformed here, in the worker, by the same
    ``InputTransform`` (float32 out; ``on_after_batch_transfer`` leaves float images as they are)."""

    def __init__(self, paths: list[Path], transform: InputTransform):
        self.paths, self.transform = paths, transform

    def __len__(self) -> int:
        return len(self.paths)

    def __getitem__(self, index: int) -> dict[str, Any]:
        return {"image": self.transform.single(read_image(self.paths[index])), "key": self.paths[index].stem}


def _every_shard(urls):
    """A node/worker splitter that keeps every shard (for reads every rank must do in full)."""
    yield from urls


class CountedShards:
    """A pipeline stage that compares the samples read from each shard with the manifest's count.

    Placed right after the shard reader, where a shard's samples arrive one run after another. When
    the stream moves to another shard, or ends, the run just finished must hold the manifest's
    count (a whole multiple of it for a repeating stream, where one shard may follow itself); an
    evaluation stream (read in full by every rank) that ends must also have read every shard of
    this worker. So an epoch that
    reads fewer (or more) samples than the manifest lists is an error naming the shard, even where
    size and checksum agree (a manifest edited, or written for other shards). A training stream
    never ends; one cut at the epoch's batch count stops mid-run and is not checked there.
    """

    def __init__(self, expected: dict[str, int], urls: list[str], repeat: bool, worker_split: bool, where: Path,
                 objects: dict[str, frozenset[str]] | None = None):  # fmt: skip
        self.expected, self.urls, self.repeat = expected, urls, repeat
        self.worker_split, self.where = worker_split, where
        self.objects = objects or {}

    def _check_run(self, url: str, count: int) -> None:
        expected = self.expected[url]
        if count != expected and not (self.repeat and expected and count % expected == 0):
            raise DatasetError(f"{url}: {count} samples read, {self.where} lists {expected}; the shard and its "
                               "manifest disagree (python -m data_gen verify checks the whole dataset)")  # fmt: skip

    def __call__(self, samples):
        url, count, seen = None, 0, set()
        for sample in samples:
            if sample["__url__"] != url:
                if url is not None:
                    self._check_run(url, count)
                url, count = sample["__url__"], 0
                seen.add(url)
            count += 1
            listed = self.objects.get(url)
            if listed is not None and object_of_sample_key(sample["__key__"]) not in listed:
                raise DatasetError(f"{url}: sample {sample['__key__']} is of none of the objects {self.where} lists "
                                   "for this shard (python -m data_gen verify checks the whole dataset)")  # fmt: skip
            yield sample
        if url is not None:
            self._check_run(url, count)
        if self.repeat:  # a repeating (training) stream's shards are also split by rank: no "unread" check
            return
        mine = self.urls
        info = torch.utils.data.get_worker_info()
        if self.worker_split and info is not None:
            mine = self.urls[info.id :: info.num_workers]  # what wds.split_by_worker gave this worker
        for unread in [u for u in mine if u not in seen and self.expected[u] > 0]:
            raise DatasetError(f"{unread}: no samples read, {self.where} lists {self.expected[unread]}")


class _KeepObjects:
    """A ``select`` predicate: the samples of the named objects (``object_key``s) only."""

    def __init__(self, keys: frozenset[str]):
        self.keys = keys

    def __call__(self, sample: dict[str, Any]) -> bool:
        return object_of_sample_key(sample["__key__"]) in self.keys


class NUMDataModule(pl.LightningDataModule):
    """NUM shards for UPNet.

    Args:
        root: the dataset folder (with ``manifest.json``).
        metric: the target metric (``psnr``, ``ssim``, ``mse``, ``lpips``).
        nside: the target anchor count (1 → 12, 2 → 48, 3 → 108).
        backbone: timm model name whose data config gives the image transform.
        image_size: override the transform's size (resize to this, no crop) for small CPU models.
        mean, std: override the normalisation (per channel).
        batch_size: per rank.
        num_workers: loader processes per rank.
        shuffle_buffer: samples in the training shuffle buffer.
        seed: seeds the training order (shards and shuffle buffer), drawn afresh for every epoch, rank
            and worker (``pun_lightning.training.order``); None: the fit's ``seed_everything``.
        predict_source: what ``predict`` reads: a split name (``test``, ``heldout``, ...) or a folder of
            images (PNG/JPEG; any size, RGB composited on white).
        check: how a shard is checked against the manifest the first time this process reads it:
            ``full`` (its size and SHA-256: 5.7 s per GB on a 2-core CPU without SHA instructions,
            ``benchmarks/shard_checks.py``) or ``size`` (its byte count only).
        train_objects_per_category: train on only this many of each category's train objects (the
            first by name, so a smaller set is part of every larger one; ``train_objects``); val, test
            and held-out are unchanged. None: every train object. The training-set-size ablation
            (configs/sweeps/data.yaml) varies this, so every size is measured on the same objects.
    """

    def __init__(
        self,
        root: str = "data/quickstart",
        metric: str = "psnr",
        nside: int = 2,
        backbone: str = "vit_small_patch16_224",
        image_size: int | None = None,
        mean: tuple[float, float, float] | None = None,
        std: tuple[float, float, float] | None = None,
        batch_size: int = 32,
        num_workers: int = 2,
        shuffle_buffer: int = 1000,
        seed: int | None = None,
        predict_source: str = "test",
        check: Literal["full", "size"] = "full",
        train_objects_per_category: int | None = None,
    ):
        super().__init__()
        self.save_hyperparameters()
        check_metric(metric)
        self.num_anchors = num_anchors(nside)
        if check not in ("full", "size"):
            raise ValueError(f"data.check: {check!r}; expected 'full' (size and SHA-256) or 'size'")
        per_category = train_objects_per_category
        if per_category is not None and (isinstance(per_category, bool) or not isinstance(per_category, int)
                                         or per_category < 1):  # fmt: skip
            raise ValueError(f"data.train_objects_per_category: {per_category!r}; expected a positive number of "
                             "objects, or null for all")  # fmt: skip
        counts = {"batch_size": (batch_size, 1), "num_workers": (num_workers, 0), "shuffle_buffer": (shuffle_buffer, 0)}
        for key, (value, low) in counts.items():
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise ValueError(f"data.{key}: {value!r}; expected a whole number of at least {low}")
        if image_size is not None and (isinstance(image_size, bool) or not isinstance(image_size, int)
                                       or image_size < 1):  # fmt: skip
            raise ValueError(f"data.image_size: {image_size!r}; expected a positive number of pixels, or null")
        self.root = Path(root)
        self._manifest: dict[str, Any] | None = None
        self._verified: set[tuple[str, int, int]] = set()  # (shard, size, mtime) checked in this process
        self._input_transform: InputTransform | None = None

    @property
    def manifest(self) -> dict[str, Any]:
        if self._manifest is None:
            self._manifest = read_manifest(self.root)
            self._check(self._manifest)
        return self._manifest

    def _check(self, manifest: dict[str, Any]) -> None:
        metric, nside = self.hparams.metric, self.hparams.nside
        where = self.root / MANIFEST_FILE
        if metric not in manifest["metrics"]:
            reason = (
                f" ({manifest['lpips_unavailable_reason']})"
                if metric == "lpips" and manifest.get("lpips_unavailable_reason")
                else ""
            )
            raise DatasetError(
                f"{where}: data.metric={metric!r} is not in this dataset (it has {manifest['metrics']}){reason}"
            )
        if nside not in manifest["nsides"]:
            counts = [num_anchors(n) for n in manifest["nsides"]]
            raise DatasetError(
                f"{where}: data.nside={nside} ({self.num_anchors} anchors) is not in this dataset "
                f"(it has nside {manifest['nsides']}, i.e. {counts} anchors)"
            )

    def split_urls(self, split: str) -> list[str]:
        """Shard paths of a split (empty for a split the dataset does not have), each checked against the
        manifest the first time this process reads it (``check``)."""
        shards = self.manifest["splits"].get(split, {}).get("shards", [])
        return [self._checked(shard) for shard in shards]

    def _checked(self, shard: str) -> str:
        """The path of ``shard`` once its size (and, with ``check: full``, SHA-256) match the manifest."""
        path, where = self.root / shard, self.root / MANIFEST_FILE
        entry = self.manifest.get("shards", {}).get(shard)
        if entry is None:
            raise DatasetError(f"{where}: a split lists {shard} but 'shards' has no entry for it")
        if not path.is_file():
            raise DatasetError(f"{path}: listed in {where} but missing")
        stat = path.stat()
        key = (shard, stat.st_size, stat.st_mtime_ns)
        if key in self._verified:
            return str(path)
        check_shard(path, entry, where, full=self.hparams.check == "full")
        self._verified.add(key)
        return str(path)

    def counted_shards(self, urls: list[str], repeat: bool) -> CountedShards:
        """The stage that holds each shard read to the manifest's sample count (``CountedShards``)."""
        shards = self.manifest["shards"]
        expected = {str(self.root / name): entry["samples"] for name, entry in shards.items()}
        objects = {str(self.root / name): frozenset(object_key(*obj.split("/", 1)) for obj in entry["objects"])
                   for name, entry in shards.items() if "objects" in entry}  # fmt: skip
        return CountedShards(expected, urls, repeat, worker_split=True, where=self.root / MANIFEST_FILE,
                              objects=objects)  # fmt: skip

    def split_size(self, split: str) -> int:
        return self.manifest["splits"].get(split, {}).get("samples", 0)

    # -- transforms ------------------------------------------------------------------------------

    def input_transform(self) -> InputTransform:
        """The image transform of the backbone's timm data config (deterministic, as in the paper), as
        ``create_transform(**config, is_training=False)`` builds it: resize to ⌊size / crop_pct⌋, centre
        crop ``size``; ``image_size`` sets the size with no crop. Only timm's default ``center`` crop mode
        is supported (every ViT config has it)."""
        import timm  # deferred: the backbone's library, 1 s to import, which `fit --help` does not need
        from timm.data import resolve_data_config

        config = resolve_data_config({}, pretrained_cfg=timm.get_pretrained_cfg(self.hparams.backbone).to_dict())
        if self.hparams.image_size is not None:
            config.update(input_size=(3, self.hparams.image_size, self.hparams.image_size), crop_pct=1.0)
        if self.hparams.mean is not None:
            config["mean"] = tuple(self.hparams.mean)
        if self.hparams.std is not None:
            config["std"] = tuple(self.hparams.std)
        height, width = config["input_size"][1:]
        if height != width or config.get("crop_mode", "center") != "center":
            problem = f"its data config {config} is not a square centre crop, which is all InputTransform runs"
            raise ValueError(f"data.backbone={self.hparams.backbone!r}: {problem}")
        resize = math.floor(height / config["crop_pct"])
        mean, std = tuple(config["mean"]), tuple(config["std"])
        return InputTransform(resize, height, mean, std, interpolation=config["interpolation"])

    def sample_decoder(self) -> SampleDecoder:
        """The loaders' per-sample stage, run in the workers: a shard sample → image pixels, target, pose,
        key and category (``benchmarks/datamodule.py`` swaps in the earlier per-sample PIL transform)."""
        return SampleDecoder(umap_key(self.hparams.metric, self.hparams.nside), self.num_anchors)

    def on_after_batch_transfer(self, batch: Any, dataloader_idx: int) -> Any:
        """The batch's uint8 ``image`` pixels → the ViT's input, on the device they were moved to
        (``input_transform``); float images (a folder's, transformed in its workers) pass as they are."""
        image = batch.get("image") if isinstance(batch, dict) else None
        if isinstance(image, torch.Tensor) and image.dtype == torch.uint8:
            if self._input_transform is None:
                self._input_transform = self.input_transform()
            batch["image"] = self._input_transform(batch["image"])
        return batch

    # -- loaders ---------------------------------------------------------------------------------

    def _world(self) -> int:
        return self.trainer.world_size if self.trainer is not None else 1

    def train_objects(self) -> list[str]:
        """The objects ``fit`` trains on (``category/instance_id``): the train split's, or with
        ``train_objects_per_category`` the first that many of each category by name. A category with
        fewer train objects than that is an error naming it (never a smaller set in silence)."""
        objects = list(self.manifest["splits"].get("train", {}).get("objects", []))
        count = self.hparams.train_objects_per_category
        if count is None:
            return objects
        by_category: dict[str, list[str]] = {}
        for name in objects:
            by_category.setdefault(name.split("/", 1)[0], []).append(name)
        short = {category: len(names) for category, names in sorted(by_category.items()) if len(names) < count}
        if short:
            raise DatasetError(f"{self.root / MANIFEST_FILE}: data.train_objects_per_category={count}, but these "
                               f"categories have fewer train objects: {short}")  # fmt: skip
        return [name for category in sorted(by_category) for name in sorted(by_category[category])[:count]]

    def _kept(self) -> _KeepObjects | None:
        """The filter of the train stream to ``train_objects`` (None: the whole split is trained on)."""
        if self.hparams.train_objects_per_category is None:
            return None
        return _KeepObjects(frozenset(object_key(*name.split("/", 1)) for name in self.train_objects()))

    def train_size(self) -> int:
        """Samples per training epoch: the split's, or its share for ``train_objects`` (objects have the
        same number of views)."""
        samples = self.split_size("train")
        everything = len(self.manifest["splits"].get("train", {}).get("objects", []))
        if self.hparams.train_objects_per_category is None or not everything:
            return samples
        return round(samples * len(self.train_objects()) / everything)

    def _train_urls(self) -> list[str]:
        """The train shards (``fit`` needs some; ``test`` and ``predict`` do not); with
        ``train_objects_per_category``, those that hold one of ``train_objects``."""
        if self.split_size("train") == 0:
            raise DatasetError(f"{self.root / MANIFEST_FILE}: the train split is empty")
        if self.hparams.train_objects_per_category is None:
            return self.split_urls("train")
        kept = set(self.train_objects())
        shards = self.manifest["splits"]["train"]["shards"]
        urls = [self._checked(shard) for shard in shards
                if kept & set(self.manifest["shards"].get(shard, {}).get("objects", []))]  # fmt: skip
        if not urls:
            raise DatasetError(f"{self.root / MANIFEST_FILE}: no train shard lists any of the objects that "
                               "data.train_objects_per_category keeps")  # fmt: skip
        return urls

    def train_dataloader(self):
        urls = self._train_urls()
        batch_size, world = self.hparams.batch_size, self._world()
        if len(urls) < world:
            raise DatasetError(
                f"{self.root}: {len(urls)} train shards for {world} ranks; regenerate with smaller objects_per_shard"
            )
        order = EpochOrder(self.train_seed())  # a new order every epoch (pun_lightning.training.order)
        dataset = wds.DataPipeline(
            wds.SimpleShardList(urls),
            wds.split_by_node,
            wds.split_by_worker,
            EpochShards(order),
            wds.tarfile_to_samples(),
            self.counted_shards(urls, repeat=True),
        )
        kept = self._kept()
        if kept is not None:  # train_objects_per_category: the kept objects' samples only
            dataset = dataset.compose(wds.select(kept))
        dataset = dataset.compose(EpochShuffle(order, self.hparams.shuffle_buffer), wds.map(self.sample_decoder()),
                                  wds.batched(batch_size, partial=False))  # fmt: skip
        batches_per_rank = max(1, math.ceil(self.train_size() / (batch_size * world)))
        # the length lets Lightning's progress bar show n/N and the time left; with_epoch makes it true
        loader = EpochLoader(dataset, order, self._current_epoch, batch_size=None, num_workers=self.hparams.num_workers)
        return loader.with_epoch(batches_per_rank).with_length(batches_per_rank, silent=True)

    def train_seed(self) -> int:
        """The seed of the training order: ``data.seed``, else the fit's ``seed_everything`` (Lightning's
        ``PL_GLOBAL_SEED``), else 0; each epoch draws its own order from it."""
        if self.hparams.seed is not None:
            return int(self.hparams.seed)
        return int(os.environ.get("PL_GLOBAL_SEED", 0))

    def _current_epoch(self) -> int | None:
        return self.trainer.current_epoch if self.trainer is not None else None

    def eval_batches(self, split: str) -> int:
        """The number of batches the ``split``'s loader gives: each worker batches its own shards
        (``split_by_worker``: shards ``w``, ``w + W``, ...) and ends with a partial batch, so the count is
        Σ_w ⌈samples of worker w / batch size⌉, from the manifest's per-shard counts."""
        names = self.manifest["splits"].get(split, {}).get("shards", [])
        workers = max(1, min(self.hparams.num_workers, len(names)))
        samples = [self.manifest["shards"][name]["samples"] for name in names]
        return sum(math.ceil(sum(samples[w::workers]) / self.hparams.batch_size) for w in range(workers))

    def _eval_loader(self, split: str):
        urls = self.split_urls(split)
        if not urls:
            raise DatasetError(f"{self.root}: the {split!r} split is empty")
        # Every rank evaluates the whole split: webdataset cannot split shards into equal batch counts,
        # and unequal counts deadlock the ranks' metric syncs. Duplicates leave means and correlations
        # unchanged; only time is spent twice.
        dataset = (
            wds.WebDataset(
                urls,
                nodesplitter=_every_shard,
                workersplitter=wds.split_by_worker,
                shardshuffle=False,
                empty_check=False,
            )
            .compose(self.counted_shards(urls, repeat=False))
            .map(self.sample_decoder())
            .batched(self.hparams.batch_size, partial=True)
        )
        workers = min(self.hparams.num_workers, len(urls))
        loader = wds.WebLoader(dataset, batch_size=None, num_workers=workers)
        return loader.with_length(self.eval_batches(split), silent=True)  # n/N on the progress bar

    def val_dataloader(self):
        return self._eval_loader("val")

    @property
    def test_splits(self) -> list[str]:
        """The splits ``test`` reads, in loader order: ``test`` and ``heldout``, those the dataset has
        (an imported official object may sit in ``heldout`` alone)."""
        splits = [split for split in ("test", "heldout") if self.manifest["splits"].get(split, {}).get("shards")]
        if not splits:
            raise DatasetError(f"{self.root}: no 'test' or 'heldout' split to test on")
        return splits

    def test_dataloader(self):
        return [self._eval_loader(split) for split in self.test_splits]

    def predicts_from_images(self) -> bool:
        """Whether ``predict`` reads a folder of images (then it needs no dataset)."""
        return self.hparams.predict_source not in ("train", *EVAL_SPLITS)

    def predict_dataloader(self):
        source = self.hparams.predict_source
        if not self.predicts_from_images():
            return self._eval_loader(source)
        folder = Path(source)
        if not folder.is_dir():
            raise DatasetError(f"data.predict_source: {source!r} is neither a split name nor a folder of images")
        return torch.utils.data.DataLoader(
            _ImageFolder(image_paths(folder), self.input_transform()),
            batch_size=self.hparams.batch_size,
            num_workers=self.hparams.num_workers,
        )

    def target_statistics(self, max_samples: int = 20_000) -> tuple[torch.Tensor, torch.Tensor]:
        """Per-anchor mean and std of the train targets (for standardisation), from at most ``max_samples``."""
        key = umap_key(self.hparams.metric, self.hparams.nside)
        values = []
        kept = self._kept()
        # Every rank reads the same shards here, so that all ranks standardise alike.
        for sample in wds.WebDataset(self._train_urls(), shardshuffle=False, nodesplitter=_every_shard,
                                     workersplitter=_every_shard, empty_check=False):  # fmt: skip
            if kept is not None and not kept(sample):
                continue
            values.append(decode_umap(sample[key], _where(sample), key, self.num_anchors))
            if len(values) >= max_samples:
                break
        stacked = torch.from_numpy(np.stack(values).astype(np.float32))
        return stacked.mean(dim=0), stacked.std(dim=0).clamp_min(1e-6)
