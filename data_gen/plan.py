"""The chunk plan: a dataset's objects, split and grouped into the chunks that become shards.

The objects of one split, in a seeded order, ``objects_per_shard`` at a time; chunk ``c`` of split
``s`` becomes shard ``s-<c>.tar``. The plan depends only on the config, so the parts of a job array
(``--shard-index i --num-shards n``) take every n-th chunk with no coordination.
"""

from __future__ import annotations

import dataclasses

from data_gen.config import GenerateConfig
from data_gen.objects.sources import ObjectRef
from data_gen.splits import assign_splits, unit_hash
from pun_lightning.formats import shards


@dataclasses.dataclass(frozen=True)
class Chunk:
    """A group of objects of one split that becomes one shard."""

    split: str
    index: int
    refs: tuple[ObjectRef, ...]

    @property
    def name(self) -> str:
        return shards.shard_name(self.split, self.index)


def plan_chunks(config: GenerateConfig) -> list[Chunk]:
    """Every chunk of the dataset, in a fixed order (split, then chunk index)."""
    by_split: dict[str, list[ObjectRef]] = {split: [] for split in shards.SPLITS}
    refs = config.objects.refs()
    assignment = assign_splits([(ref.category, ref.instance_id) for ref in refs], config.splits)
    for ref in refs:
        by_split[assignment[ref.category, ref.instance_id]].append(ref)
    chunks = []
    for split, refs in by_split.items():
        # A seeded order mixes categories within shards (better shuffling) and is stable.
        refs.sort(key=lambda ref: unit_hash(config.splits.seed, "order", ref.name))
        size = config.objects_per_shard
        chunks += [
            Chunk(split, start // size, tuple(refs[start : start + size])) for start in range(0, len(refs), size)
        ]
    return chunks
