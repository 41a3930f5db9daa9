"""Splits stratified by category (no Blender): 8:1:1 within each category, stable, held-out categories apart."""

import collections
from pathlib import Path

import pytest
import yaml

from data_gen.config import config_from_dict
from data_gen.plan import plan_chunks
from data_gen.splits import SplitConfig, assign_splits, split_counts

REPO = Path(__file__).resolve().parents[2]


def _objects(counts: dict[str, int]) -> list[tuple[str, str]]:
    return [(category, f"i{index:03d}") for category, count in counts.items() for index in range(count)]


SIZES = [(1, (1, 0, 0)), (2, (2, 0, 0)), (3, (1, 1, 1)), (4, (2, 1, 1)), (8, (6, 1, 1)), (10, (8, 1, 1)),
         (25, (20, 3, 2)), (100, (80, 10, 10))]  # fmt: skip


@pytest.mark.parametrize(("count", "expected"), SIZES)
def test_each_category_is_split_8_1_1_with_a_val_and_a_test_object_from_3_instances(count, expected):
    assert split_counts(count, SplitConfig()) == expected
    assignment = assign_splits(_objects({"mug": count}), SplitConfig())
    counts = collections.Counter(assignment.values())
    assert (counts["train"], counts["val"], counts["test"]) == expected


def test_the_quickstart_split_has_every_category_in_val_and_test():
    config = config_from_dict(yaml.safe_load((REPO / "configs" / "data" / "quickstart.yaml").read_text()))
    per_category = collections.defaultdict(collections.Counter)
    for chunk in plan_chunks(config):
        for ref in chunk.refs:
            per_category[ref.category][chunk.split] += 1
    for category, counts in per_category.items():
        if category in ("car", "chair"):
            assert counts == {"heldout": 8}
        else:
            assert counts == {"train": 6, "val": 1, "test": 1}, category
    assert len(per_category) == 16


def test_the_split_is_stable_under_reordering_and_adding_objects():
    config = SplitConfig()
    objects = _objects({"mug": 20, "lamp": 9, "car": 4})
    before = assign_splits(objects, config)
    assert assign_splits(list(reversed(objects)), config) == before  # the order objects are listed in
    assert all(split == "heldout" for (category, _), split in before.items() if category == "car")
    after = assign_splits([*objects, ("mug", "new-one")], config)
    moved = [key for key in before if after[key] != before[key]]
    assert all(category == "mug" for category, _ in moved) and len(moved) <= 2  # only at the rank boundaries
    assert assign_splits(objects, SplitConfig(seed=1)) != before  # the seed salts the ranking
