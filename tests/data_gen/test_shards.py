"""The shard writer without Blender: temporary name, sidecar, and bytes that depend on the samples alone."""

import json
import tarfile

import numpy as np

from data_gen.shards import MEMBER_MTIME, ShardWriter
from pun_lightning.formats import shards


def _write(out_dir, samples):
    out_dir.mkdir()
    writer = ShardWriter(out_dir, "train", 3)
    for sample in samples:
        writer.write(sample)
    writer.add_object("mug/a")
    assert (out_dir / "train-000003.tar.tmp").is_file() and not (out_dir / "train-000003.tar").exists()
    return writer.finish(metrics=["psnr"], lpips_unavailable_reason=None)


def test_the_same_samples_give_byte_identical_shards_and_a_sidecar_that_says_so(tmp_path):
    samples = [{"__key__": shards.sample_key("mug", "a", view), shards.POSE_KEY: shards.encode_npy(np.eye(4)),
                shards.umap_key("psnr", 1): shards.encode_npy(np.full(12, 20.0 + view, np.float32))}
               for view in range(3)]  # fmt: skip
    first, second = _write(tmp_path / "one", samples), _write(tmp_path / "two", samples)
    assert first["sha256"] == second["sha256"] == shards.file_sha256(tmp_path / "one" / "train-000003.tar")
    assert first["bytes"] == (tmp_path / "one" / "train-000003.tar").stat().st_size
    assert first["samples"] == 3 and first["objects"] == ["mug/a"] and first["shard"] == "train-000003.tar"
    assert json.loads((tmp_path / "one" / "train-000003.json").read_text())["sha256"] == first["sha256"]
    assert not list((tmp_path / "one").glob("*.tmp"))
    with tarfile.open(tmp_path / "one" / "train-000003.tar") as archive:
        assert {member.mtime for member in archive} == {MEMBER_MTIME}
        assert len(archive.getmembers()) == 6  # two members per sample
