"""Train/val/test splits by object, never by image (PROTOCOL §2).

Stratified by category: within each category, instances go 8:1:1 to train/val/test (rounded, with
at least one val and one test object in every category of 3 or more instances), ranked by a
seeded hash of the instance id, so the split is the same on every machine and adding instances to
a category moves only objects at its rank boundaries. Held-out categories go entirely to the
test-only split ``heldout`` (defaults: the paper's 11 + 2 layout, car and chair held out).

(Before 2026-12-16 each object was placed by its own hash alone: 8:1:1 held only on average, and
the quickstart's split was 84/19/9 with three categories lacking a val or test object.)
"""

from __future__ import annotations

import dataclasses
import hashlib
import math


@dataclasses.dataclass(frozen=True)
class SplitConfig:
    """How objects are split.

    Attributes:
        heldout_categories: categories kept out of training entirely (split ``heldout``).
        train_fraction: share of each other category's instances in ``train``.
        val_fraction: share in ``val``; the rest go to ``test``.
        seed: salt of the instance-id hash.
    """

    heldout_categories: tuple[str, ...] = ("car", "chair")
    train_fraction: float = 0.8
    val_fraction: float = 0.1
    seed: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "heldout_categories", tuple(self.heldout_categories))
        if not (0 <= self.train_fraction and 0 <= self.val_fraction and self.train_fraction + self.val_fraction <= 1):
            raise ValueError(
                f"splits: train_fraction {self.train_fraction} and val_fraction {self.val_fraction} "
                "must be non-negative and sum to at most 1"
            )


def unit_hash(*parts: object) -> float:
    """A deterministic number in [0, 1) from the parts (SHA-256; the same on every machine)."""
    digest = hashlib.sha256("/".join(str(part) for part in parts).encode()).hexdigest()
    return int(digest[:16], 16) / 2**64


def split_counts(count: int, config: SplitConfig) -> tuple[int, int, int]:
    """(train, val, test) sizes of a category of ``count`` instances: train and val are the fractions
    rounded half up, test the rest (8:1:1 by default); once the category has 3 instances, val and test
    get at least one object each (taken from train) unless their fraction is 0."""
    train = min(count, math.floor(config.train_fraction * count + 0.5))
    val = min(count - train, math.floor(config.val_fraction * count + 0.5))
    test = count - train - val
    if count >= 3:
        test_fraction = 1.0 - config.train_fraction - config.val_fraction
        for wants, fraction in (("val", config.val_fraction), ("test", test_fraction)):
            if fraction > 1e-9 and (val if wants == "val" else test) == 0 and train > 0:
                train -= 1
                if wants == "val":
                    val += 1
                else:
                    test += 1
    return train, val, test


def assign_splits(objects: list[tuple[str, str]], config: SplitConfig) -> dict[tuple[str, str], str]:
    """``train``, ``val``, ``test`` or ``heldout`` for every ``(category, instance_id)``.

    Within each category the instances are ranked by a seeded hash of their id; the first
    ``val`` ranks go to val, the next ``test`` to test and the rest to train (``split_counts``). The
    assignment depends only on the category's own instance ids (not on the order they are listed,
    the machine, or other categories), and adding an instance moves at most the objects at the two
    rank boundaries; a category of 3 or more instances always has a val and a test object.
    """
    by_category: dict[str, list[str]] = {}
    for category, instance_id in objects:
        by_category.setdefault(category, []).append(instance_id)
    assignment = {}
    for category, instances in by_category.items():
        if category in config.heldout_categories:
            assignment.update({(category, instance): "heldout" for instance in instances})
            continue
        ranked = sorted(set(instances), key=lambda instance: (unit_hash(config.seed, category, instance), instance))
        _, val, test = split_counts(len(ranked), config)
        for rank, instance in enumerate(ranked):
            assignment[category, instance] = "val" if rank < val else "test" if rank < val + test else "train"
    return assignment
