"""Train/val/test splits by object, never by image (PROTOCOL §2).

Per category, instances go 8:1:1 to train/val/test by a seeded hash of the instance id, so the
assignment of an object never depends on which other objects exist (adding instances or running on
another machine keeps every split stable). Held-out categories go entirely to the test-only split
``heldout`` (defaults: the paper's 11 + 2 layout, car and chair held out).
"""

from __future__ import annotations

import dataclasses
import hashlib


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


def assign_split(category: str, instance_id: str, config: SplitConfig) -> str:
    """``train``, ``val``, ``test`` or ``heldout`` for one object."""
    if category in config.heldout_categories:
        return "heldout"
    position = unit_hash(config.seed, category, instance_id)
    if position < config.train_fraction:
        return "train"
    if position < config.train_fraction + config.val_fraction:
        return "val"
    return "test"
