"""``verify`` on tiny datasets whose shards and manifest agree but whose samples do not (no Blender)."""

import json

import pytest

from data_gen.verify import VerificationError, verify
from pun_lightning.formats import shards as schema


def test_a_clean_tiny_dataset_verifies(make_tiny_dataset, tmp_path):
    assert verify(make_tiny_dataset(tmp_path / "ok")).startswith("48 samples in 6 shards verified")


def test_two_samples_with_one_key_are_refused(make_tiny_dataset, tmp_path):
    def same_object(sample):  # train01's views take train00's keys
        sample["__key__"] = sample["__key__"].replace("__train01__", "__train00__")
        meta = json.loads(sample[schema.META_KEY])
        meta["instance_id"] = meta["instance_id"].replace("train01", "train00")
        sample[schema.META_KEY] = json.dumps(meta).encode()

    root = make_tiny_dataset(tmp_path / "dup", edit=same_object)
    with pytest.raises(
        VerificationError, match=r"train-000000\.tar: sample key 'mug__train00__v000' also in .*train-000000\.tar"
    ):
        verify(root)


def test_metadata_that_names_another_sample_is_refused(make_tiny_dataset, tmp_path):
    def wrong_view(sample):
        meta = json.loads(sample[schema.META_KEY])
        meta["view_index"] = 7 if meta["view_index"] == 0 else meta["view_index"]
        sample[schema.META_KEY] = json.dumps(meta).encode()

    root = make_tiny_dataset(tmp_path / "meta", edit=wrong_view)
    with pytest.raises(
        VerificationError,
        match=r"heldout-000000\.tar sample car__heldout00__v000: key 'meta\.json' names sample 'car__heldout00__v007'",
    ):
        verify(root)


def test_a_manifest_that_is_not_json_is_a_verification_error(make_tiny_dataset, tmp_path):
    root = make_tiny_dataset(tmp_path / "json")
    (root / "manifest.json").write_text("{cut")
    with pytest.raises(VerificationError, match=r"manifest\.json: not valid JSON"):
        verify(root)
