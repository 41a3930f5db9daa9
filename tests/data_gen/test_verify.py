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


def test_the_complexity_analysis_reads_shards_as_every_reader_does(make_tiny_dataset, tmp_path):
    """`complexity` read shards without the manifest's size and SHA check; inf labels gave NaN with exit 0;
    a NaN complexity member was taken for an absent one."""
    import numpy as np

    from data_gen.complexity import read_dataset
    from pun_lightning.formats import shards as schema
    from pun_lightning.formats.shards import DatasetError

    def infinite(sample):
        if sample["__key__"] == schema.sample_key("mug", "train00", 1):
            sample[schema.umap_key("psnr", 2)] = schema.encode_npy(np.full(48, np.inf, np.float32))

    root = make_tiny_dataset(tmp_path / "inf", edit=infinite)
    with pytest.raises(DatasetError, match=r"sample mug__train00__v001: key 'umap\.psnr\.n2\.npy' has 48 non-finite"):
        read_dataset(root)

    def nan_complexity(sample):
        values = np.zeros((len(schema.COMPLEXITY_MEASURES), 48), np.float32)
        if sample["__key__"] == schema.sample_key("mug", "train00", 2):
            values[0, 0] = np.nan
        sample[schema.complexity_key(2)] = schema.encode_npy(values)

    root = make_tiny_dataset(tmp_path / "nan", edit=nan_complexity)
    with pytest.raises(DatasetError, match=r"mug__train00__v002: key 'complexity\.n2\.npy' has 1 non-finite"):
        read_dataset(root)

    root = make_tiny_dataset(tmp_path / "cut")
    shard = next(root.glob("train-*.tar"))
    shard.write_bytes(shard.read_bytes()[:-512])
    with pytest.raises(DatasetError, match=rf"{shard}: \d+ bytes, .*manifest\.json says \d+: the shard was cut"):
        read_dataset(root)
