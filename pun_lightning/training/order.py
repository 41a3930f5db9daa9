"""The training stream's order: drawn afresh for every epoch, rank and loader worker, from one seed.

A training epoch iterates the loader again, which starts its workers again; each rebuilds its part of
the pipeline. So an order drawn from a fixed seed would be the same every epoch (webdataset's
``WebDataset(seed=...)`` and ``shuffle(seed=...)`` are: every fit before this module read one order).
Here every random choice is drawn from ``(seed, epoch, rank, worker, purpose)``:

- ``EpochShards``: the worker's shards (after ``split_by_node`` and ``split_by_worker``), visited in
  a new order on each pass, the passes without end (the stream repeats; ``with_epoch`` cuts it);
- ``EpochShuffle``: a shuffle buffer over the samples;
- ``EpochLoader``: the ``WebLoader`` that sets the epoch of both before its workers start: the
  trainer's ``current_epoch`` when a trainer runs it (so a resumed fit reads the epoch it resumes),
  else the count of its own iterations.

The same seed and epoch give the same order, to the sample; another epoch or seed, another order.
"""

from __future__ import annotations

import hashlib
import itertools
import random
from collections.abc import Iterable, Iterator
from typing import Any

import torch
import webdataset as wds


class EpochOrder:
    """The seed and the current epoch, shared by a pipeline's random stages (set by ``EpochLoader``)."""

    def __init__(self, seed: int):
        self.seed, self.epoch = int(seed), 0

    def rng(self, purpose: str) -> random.Random:
        """A generator for one purpose of this epoch, in this rank and loader worker."""
        distributed = torch.distributed.is_available() and torch.distributed.is_initialized()
        rank = torch.distributed.get_rank() if distributed else 0
        info = torch.utils.data.get_worker_info()
        worker = info.id if info is not None else 0
        key = f"{self.seed}/{self.epoch}/{rank}/{worker}/{purpose}".encode()
        return random.Random(int.from_bytes(hashlib.sha256(key).digest()[:8], "big"))


class EpochShards:
    """A pipeline stage over shard descriptions (``{"url": ...}``): all of them, pass after pass, each
    pass in its own order."""

    def __init__(self, order: EpochOrder):
        self.order = order

    def __call__(self, shards: Iterable[dict[str, Any]]) -> Iterator[dict[str, Any]]:
        shards = list(shards)
        if not shards:
            return
        for repetition in itertools.count():
            visit = list(shards)
            self.order.rng(f"shards/{repetition}").shuffle(visit)
            yield from visit


class EpochShuffle:
    """A pipeline stage: a buffer of ``size`` samples, each step yielding one drawn at random from it."""

    def __init__(self, order: EpochOrder, size: int):
        self.order, self.size = order, max(1, int(size))

    def __call__(self, samples: Iterable[Any]) -> Iterator[Any]:
        rng, buffer = self.order.rng("samples"), []
        for sample in samples:
            buffer.append(sample)
            if len(buffer) >= self.size:
                index = rng.randrange(len(buffer))
                buffer[index], buffer[-1] = buffer[-1], buffer[index]
                yield buffer.pop()
        rng.shuffle(buffer)
        yield from buffer


class EpochLoader(wds.WebLoader):
    """A ``WebLoader`` whose every iteration is an epoch: ``order.epoch`` is set before the workers
    start (from ``epoch_of()``, else the count of iterations so far)."""

    def __init__(self, dataset, order: EpochOrder, epoch_of=None, **loader_args):
        super().__init__(dataset, **loader_args)
        self.order, self.epoch_of, self.iterations = order, epoch_of, 0

    def __iter__(self):
        epoch = self.epoch_of() if self.epoch_of is not None else None
        self.order.epoch = self.iterations if epoch is None else epoch
        self.iterations += 1
        return super().__iter__()
