"""A dataset folder belongs to one producer and one config; a failed start leaves it usable (no Blender)."""

from pathlib import Path

import pytest

from data_gen.config import config_from_dict
from data_gen.generate import generate
from data_gen.import_num import import_num
from data_gen.shards import FolderInUseError, claim_folder, generation_record, merge
from data_gen.verify import verify
from pun_lightning.formats import shards

FIXTURE = Path(__file__).resolve().parents[1] / "fixtures" / "num_official"
TINY = {"objects": {"categories": ["mug"], "instances_per_category": 1}, "render": {"resolution_px": 16},
        "input_views": [0], "nsides": [1]}  # fmt: skip


def test_import_num_refuses_a_folder_with_other_data_and_overwrite_replaces_it(tmp_path):
    out = tmp_path / "official"
    first = import_num(FIXTURE, out)
    again = import_num(FIXTURE, out)  # the same import into its own folder is fine
    assert again["shards"] == first["shards"]
    with pytest.raises(FolderInUseError, match=r"different config \(keys \['objects_per_shard'\] differ\)"):
        import_num(FIXTURE, out, objects_per_shard=4)
    with pytest.raises(FolderInUseError, match="made by `import-num`, not `generate`"):
        generate(config_from_dict({**TINY, "out_dir": str(out)}), progress=False)
    with pytest.raises(FolderInUseError, match="merge combines the parts of `generate`"):
        merge(out)
    verify(out)  # nothing was lost
    replaced = import_num(FIXTURE, out, objects_per_shard=4, overwrite=True)
    assert replaced["config"]["import_num"]["objects_per_shard"] == 4
    verify(out)


def test_files_of_no_recorded_dataset_are_not_written_over(tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "train-000000.tar").write_bytes(b"someone's shard")
    with pytest.raises(FolderInUseError, match=r"holds files of no recorded dataset \(train-000000\.tar\)"):
        import_num(FIXTURE, out)
    assert (out / "train-000000.tar").read_bytes() == b"someone's shard"


def test_a_failed_start_records_nothing_so_the_corrected_command_runs(tmp_path):
    out = tmp_path / "data"
    broken = config_from_dict({**TINY, "out_dir": str(out), "synthesizer": "no_such_module.Synthesizer"})
    with pytest.raises(ValueError, match=r"synthesizer: cannot import 'no_such_module\.Synthesizer'"):
        generate(broken, progress=False)
    assert not (out / shards.GENERATION_FILE).exists()
    good = config_from_dict({**TINY, "out_dir": str(out)})
    claim_folder(out, "generate", generation_record(good))  # the corrected config is accepted


@pytest.mark.parametrize("path", ["os.system", "subprocess.Popen", "builtins.exec"])
def test_a_synthesizer_class_path_is_limited_to_the_protocol_and_never_called(path, tmp_path):
    """A data config names code: ``synthesizer: os.system`` with ``synthesizer_args: {command: ...}`` ran
    the command. Only subclasses of ``data_gen.synthesize.Synthesizer`` are accepted."""
    out, witness = tmp_path / "data", tmp_path / "code-ran"
    args = {"command": f"touch {witness}"} if path == "os.system" else {"args": ["touch", str(witness)]}
    config = config_from_dict({**TINY, "out_dir": str(out), "synthesizer": path, "synthesizer_args": args})
    with pytest.raises(ValueError, match=rf"synthesizer: '{path}' is not a subclass of data_gen\.synthesize\."
                                         r"Synthesizer; .*DepthSplatSynthesizer"):  # fmt: skip
        generate(config, progress=False)
    assert not witness.exists() and not (out / shards.GENERATION_FILE).exists()


def test_missing_lpips_weights_are_refused_before_a_folder_is_made(tmp_path):
    """``generate`` (and ``evaluate``) with an ``lpips_weights`` file that is not there was a traceback from a
    worker, and left an empty output folder."""
    from pun_lightning.app.evaluate import EvaluateConfig

    out = tmp_path / "data"
    config = config_from_dict({**TINY, "out_dir": str(out), "lpips_weights": str(tmp_path / "vgg.pth")})
    with pytest.raises(ValueError, match=rf"lpips_weights: {tmp_path / 'vgg.pth'} is not a file"):
        generate(config, progress=False)
    assert not out.exists()
    with pytest.raises(ValueError, match=r"^evaluate: lpips_alex_weights: .*alex\.pth is not a file"):
        EvaluateConfig(
            out_dir=str(tmp_path / "eval"), banks=str(tmp_path), lpips_alex_weights=str(tmp_path / "alex.pth")
        )
    assert not (tmp_path / "eval").exists()


@pytest.mark.parametrize(("views", "message"), [([0, 17, 0], r"\[0\] listed more than once"),
                                                 ([], "an empty list gives no samples")])  # fmt: skip
def test_input_views_that_would_give_a_bad_dataset_are_refused(views, message):
    with pytest.raises(ValueError, match=message):
        config_from_dict({**TINY, "out_dir": "unused", "input_views": views})


def test_a_nested_value_in_an_official_file_is_reported_and_leaves_no_temporary_shard(tmp_path):
    import json
    import shutil

    source = tmp_path / "official"
    shutil.copytree(FIXTURE, source)
    path = next(source.glob("*/*")) / "uncertainties" / "viewpoint_3_offset_phi_0.json"
    values = json.loads(path.read_text())
    values["PSNR"][5] = [1.0, 2.0]  # a nested value
    path.write_text(json.dumps(values))
    manifest = import_num(source, tmp_path / "out")
    (failure,) = manifest["failures"]
    assert failure["reason"].startswith(f"{path}: key 'PSNR' must be 48 numbers")
    assert not list((tmp_path / "out").glob("*.tmp"))
    verify(tmp_path / "out")


def test_a_manifest_that_is_not_json_is_named(tmp_path):
    from pun_lightning.formats.shards import DatasetError, read_manifest

    (tmp_path / "manifest.json").write_text("{not json")
    with pytest.raises(DatasetError, match=r"manifest\.json: not valid JSON .*python -m data_gen merge"):
        read_manifest(tmp_path)
    (tmp_path / "manifest.json").write_text("{}")
    with pytest.raises(DatasetError, match=r"not a NUM manifest \(missing \['metrics'"):
        read_manifest(tmp_path)


def test_a_folder_is_held_by_one_config_at_a_time_and_each_part_by_one_run(tmp_path):
    from data_gen.shards import hold_folder

    out = tmp_path / "data"
    first = claim_folder(out, "generate", generation_record(config_from_dict({**TINY, "out_dir": str(out)})))
    other = claim_folder(out, "generate", generation_record(config_from_dict({**TINY, "out_dir": str(out),
                                                                               "nsides": [2]})))  # fmt: skip
    with hold_folder(out, first, part=0, parts=2):
        with pytest.raises(FolderInUseError, match=r"another generate run is writing this folder with another "
                                                   r"config \(keys \['nsides'\] differ\)"):  # fmt: skip
            with hold_folder(out, other):
                pass
        with pytest.raises(FolderInUseError, match=r"part 1/2 is being written by another generate run"):
            with hold_folder(out, first, part=0, parts=2):
                pass
        with hold_folder(out, first, part=1, parts=2):  # the other part of the same job array: at once
            pass
    with hold_folder(out, other):  # once the first run has ended, the folder is free
        pass
    assert claim_folder(out, "generate", first["config"]) == first  # the lock files are not dataset files


def test_overwrite_removes_only_the_datasets_files_and_never_while_another_run_writes(tmp_path):
    """`--overwrite` deleted the finished shards of a run still writing the folder (then was refused, and
    the first run died); `import-num --overwrite` deleted any JSON or tar file in the folder."""
    from data_gen.shards import hold_folder

    out = tmp_path / "data"
    record = claim_folder(out, "generate", generation_record(config_from_dict({**TINY, "out_dir": str(out)})))
    out.mkdir()
    dataset = ["train-000000.tar", "train-000000.json", "val-000001.tar.tmp", "generation.json", "manifest.json"]
    theirs = ["notes.json", "backup.tar", "train-1.tar", "README.md"]
    for name in dataset + theirs:
        (out / name).write_text(name)
    with hold_folder(out, record):  # a first run, writing
        with pytest.raises(FolderInUseError, match=r"another generate run is writing this folder; --overwrite "
                                                   r"would remove what it wrote"):  # fmt: skip
            with hold_folder(out, record, overwrite=True):
                pass
        assert sorted(path.name for path in out.iterdir() if not path.name.startswith(".")) == sorted(dataset + theirs)
    with pytest.raises(FolderInUseError, match=r"--overwrite with 2 parts: each part would remove"):
        with hold_folder(out, record, part=0, parts=2, overwrite=True):
            pass
    with hold_folder(out, record, overwrite=True):  # alone: the dataset's files go, nothing else
        assert sorted(path.name for path in out.iterdir() if not path.name.startswith(".")) == sorted(theirs)


@pytest.mark.slow
@pytest.mark.blender
def test_a_second_generate_overwrite_is_refused_without_touching_the_running_one(tmp_path):
    import subprocess
    import sys
    import time

    import yaml

    out = tmp_path / "data"
    config = tmp_path / "data.yaml"
    config.write_text(yaml.safe_dump({**TINY, "objects": {"categories": ["mug"], "instances_per_category": 40},
                                      "objects_per_shard": 1, "out_dir": str(out)}))  # fmt: skip
    command = [sys.executable, "-m", "data_gen", "generate", "--config", str(config), "--workers", "1",
               "--progress", "false"]  # fmt: skip
    first = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 240
    while not list(out.glob("*-000000.tar")) and time.monotonic() < deadline and first.poll() is None:
        time.sleep(0.2)
    finished = sorted(path.name for path in out.glob("*.tar"))
    assert finished and first.poll() is None, "the first run should be writing its second shard by now"
    second = subprocess.run([*command, "--overwrite", "true"], capture_output=True, text=True, timeout=240)
    assert second.returncode == 2, second.stderr
    assert "--overwrite would remove what it wrote" in second.stderr.strip().splitlines()[-1]
    assert set(finished) <= {path.name for path in out.glob("*.tar")}  # nothing the first wrote was removed
    _, stderr = first.communicate(timeout=600)
    assert first.returncode == 0, stderr[-2000:]
    verify(out)


def test_import_num_overwrite_keeps_the_users_files_and_a_bad_shard_size_is_one_line(tmp_path):
    import subprocess
    import sys

    out = tmp_path / "official"
    import_num(FIXTURE, out)
    (out / "notes.json").write_text("{}")
    (out / "backup.tar").write_bytes(b"mine")
    import_num(FIXTURE, out, objects_per_shard=4, overwrite=True)
    assert (out / "notes.json").read_text() == "{}" and (out / "backup.tar").read_bytes() == b"mine"
    verify(out)
    command = [sys.executable, "-m", "data_gen", "import-num", "--src", str(FIXTURE), "--out", str(tmp_path / "empty"),
               "--objects_per_shard", "-1"]  # fmt: skip
    result = subprocess.run(command, capture_output=True, text=True)
    assert result.returncode == 2 and result.stderr.strip() == (
        "import-num: --objects_per_shard must be a positive object count, got -1"
    )
    assert not (tmp_path / "empty").exists()


def test_import_num_reads_a_bomb_a_16_bit_grey_image_and_a_symlinked_instance_as_it_should(tmp_path):
    """One PNG whose header claims a huge image aborted the whole import; a 16-bit grey image imported as
    pure white; an instance linked twice was imported twice."""
    import shutil
    import struct
    import zlib

    import numpy as np
    from PIL import Image

    src = tmp_path / "num"
    shutil.copytree(FIXTURE, src)
    instance = next(path for path in src.glob("*/*") if (path / "images").is_dir())
    bomb = instance / "images" / "viewpoint_3_offset_phi_0.png"
    data = bytearray(bomb.read_bytes())  # IHDR: width and height at bytes 16-24, its CRC after them
    data[16:24] = struct.pack(">II", 200_000, 200_000)
    data[29:33] = struct.pack(">I", zlib.crc32(bytes(data[12:29])))
    bomb.write_bytes(bytes(data))
    grey = instance / "images" / "viewpoint_5_offset_phi_0.png"
    Image.fromarray(np.full((64, 64), 30_000, np.uint16)).save(grey)
    manifest = import_num(src, tmp_path / "out")
    reasons = " ".join(failure["reason"] for failure in manifest["failures"])
    assert "viewpoint_3_offset_phi_0.png: unreadable image" in reasons and len(manifest["failures"]) == 1
    import io
    import tarfile

    members = {}
    for shard in (tmp_path / "out").glob("*.tar"):
        with tarfile.open(shard) as archive:
            members |= {member.name: archive.extractfile(member).read() for member in archive.getmembers()}
    (name,) = [name for name in members if name.endswith(f"{instance.name}__v005.{shards.IMAGE_KEY}")]
    pixels = np.asarray(Image.open(io.BytesIO(members[name])))
    assert pixels.shape == (64, 64, 3) and abs(pixels.mean() - 30_000 / 65_535 * 255) < 1  # not white

    (instance.parent / "linked").symlink_to(instance, target_is_directory=True)
    with pytest.raises(ValueError, match=r"and .* are the same folder \(a symbolic link\)"):
        import_num(src, tmp_path / "again")
    assert not (tmp_path / "again").exists()


def test_a_refused_generate_setting_is_one_line_and_leaves_nothing(tmp_path):
    """A synthesizer outside the protocol was a traceback."""
    import subprocess
    import sys

    out = tmp_path / "data"
    result = subprocess.run([sys.executable, "-m", "data_gen", "generate", "--config",
                             str(Path(__file__).resolve().parents[2] / "configs" / "data" / "quickstart.yaml"),
                             "--out_dir", str(out), "--synthesizer", "os.system"],
                            capture_output=True, text=True, timeout=300)  # fmt: skip
    assert result.returncode == 1 and "Traceback" not in result.stderr, result.stderr
    assert result.stderr.strip().startswith("data_gen: synthesizer: 'os.system' is not a subclass")
    assert not out.exists()
