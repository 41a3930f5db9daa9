"""No checkpoint can run code: every loader of the project refuses a crafted pickle, before it acts.

The crafted file is a ``torch.save`` whose unpickling would create a file (``Path.touch``), the
classic shape of a malicious checkpoint. Each loader must refuse it with a one-line message naming
the file, exit non-zero where it is a command, and the file must never appear.
"""

from __future__ import annotations

import json
import pathlib
import subprocess
import sys

import numpy as np
import pytest
import torch

from pun_lightning.formats.checkpoints import CheckpointError, load_torch_file, read_checkpoint
from pun_lightning.geometry import look_at_directions


class _TouchOnLoad:
    """Unpickling this creates ``path``: any code could run there instead."""

    def __init__(self, path: pathlib.Path):
        self.path = path

    def __reduce__(self):
        return pathlib.Path.touch, (self.path,)


@pytest.fixture
def crafted(tmp_path):
    """(the crafted checkpoint, the file its unpickling would create)."""
    witness = tmp_path / "code-ran"
    path = tmp_path / "checkpoints" / "last.ckpt"
    path.parent.mkdir()
    torch.save({"state_dict": {}, "hyper_parameters": {"metric": _TouchOnLoad(witness)}, "epoch": 3}, path)
    torch.load(path, weights_only=False)  # the file is what it claims: an unsafe load runs its code
    assert witness.exists()
    witness.unlink()
    return path, witness


REFUSED = r"refused: it names getattr, which is not a tensor or plain data, and loading it could run code"


def test_the_loader_refuses_a_checkpoint_that_would_run_code_and_names_it(crafted):
    path, witness = crafted
    for load in (load_torch_file, read_checkpoint):
        with pytest.raises(CheckpointError, match=rf"--ckpt {path}: {REFUSED}"):
            load(path)
    assert not witness.exists()


def test_backbone_and_lpips_weights_are_read_the_same_way(crafted):
    from pun_lightning.metrics import load_lpips
    from pun_lightning.training import UPNet

    path, witness = crafted
    with pytest.raises(CheckpointError, match=rf"model.pretrained_path: {path}: {REFUSED}"):
        UPNet(
            backbone="vit_tiny_patch16_224",
            backbone_kwargs={"img_size": 32, "patch_size": 8, "depth": 1, "embed_dim": 16, "num_heads": 1},
            pretrained_path=str(path),
        )
    with pytest.raises(CheckpointError, match=rf"lpips_weights: {path}: {REFUSED}"):
        load_lpips(path)
    assert not witness.exists()


def _captures(folder: pathlib.Path) -> pathlib.Path:
    """A captures folder of one frame (next-view reads it before the checkpoint)."""
    folder.mkdir()
    c2w = look_at_directions(np.array([[1.0, 0.0, 0.0]]), 2.0)[0]
    (folder / "transforms.json").write_text(
        json.dumps(
            {
                "camera_angle_x": 0.5,
                "w": 32,
                "h": 32,
                "frames": [{"file_path": "a.png", "transform_matrix": c2w.tolist()}],
            }
        )
    )
    return folder


def test_every_command_refuses_it_in_one_line_and_writes_nothing(crafted, tmp_path, tiny_dataset, capsys):
    from pun_lightning.app.cli import main

    path, witness = crafted
    fit = [
        "--config",
        "tests/conf/tiny_upnet.yaml",
        "--data.root",
        str(tiny_dataset),
        f"--trainer.default_root_dir={tmp_path}",
    ]
    mesh = tmp_path / "object.obj"  # read only after the checkpoint
    mesh.write_text("v 0 0 0\n")
    commands = {
        "select": ["select", "--ckpt", str(path), "--object", str(mesh)],
        "evaluate": [
            "evaluate",
            "--ckpt",
            str(path),
            "--banks",
            str(tmp_path / "banks"),
            "--methods",
            "[pun]",
            "--out_dir",
            str(tmp_path / "eval"),
        ],
        "next-view": ["next-view", "--ckpt", str(path), "--captures", str(_captures(tmp_path / "captures"))],
        "fit FILE": ["fit", *fit, "--ckpt_path", str(path)],
        "fit last": ["fit", *fit, "--ckpt_path", "last"],  # finds tmp_path/checkpoints/last.ckpt
        "validate": ["validate", *fit, "--ckpt_path", str(path)],
        "test": ["test", *fit, "--ckpt_path", str(path)],
        "predict": ["predict", *fit, "--ckpt_path", str(path)],
    }
    before = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))
    for name, args in commands.items():
        with pytest.raises(SystemExit) as refused:
            main(args)
        message = str(refused.value.code)
        assert REFUSED in message and str(path) in message and "\n" not in message, (name, message)
        assert not witness.exists(), name
    assert sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*")) == before  # nothing written


def test_next_best_view_refuses_it(crafted):
    from pun_lightning import NextBestView

    path, witness = crafted
    with pytest.raises(CheckpointError, match=REFUSED):
        NextBestView.from_checkpoint(str(path))
    assert not witness.exists()


def test_weights_only_false_is_refused(tiny_dataset, tmp_path):
    from pun_lightning.app.cli import main

    with pytest.raises(SystemExit, match=r"--weights_only false: refused"):
        main(
            [
                "validate",
                "--config",
                "tests/conf/tiny_upnet.yaml",
                "--data.root",
                str(tiny_dataset),
                "--weights_only",
                "false",
            ]
        )


@pytest.mark.slow  # a subprocess: the message a user sees, with no traceback
def test_the_command_line_prints_no_traceback(crafted, tmp_path):
    path, witness = crafted
    mesh = tmp_path / "object.obj"  # read only after the checkpoint
    mesh.write_text("v 0 0 0\n")
    run = subprocess.run(
        [sys.executable, "-m", "pun_lightning", "select", "--ckpt", str(path), "--object", str(mesh)],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 1 and "Traceback" not in run.stderr and REFUSED in run.stderr
    assert not witness.exists()


@pytest.mark.parametrize("key, saved", [("metric", "mse"), ("nside", 4), ("image_size", 64)])
def test_a_checkpoint_of_another_metric_nside_or_image_size_is_refused(key, saved, tiny_dataset, tmp_path):
    """Lightning takes ``model`` from the checkpoint and ``data`` from the config: an MSE checkpoint resumed
    on the PSNR config kept its MSE target statistics under the PSNR label, and exited 0."""
    from pun_lightning.app.cli import main

    data = {"metric": "psnr", "nside": 2, "image_size": 32, key: saved}
    path = tmp_path / "other.ckpt"
    torch.save(
        {"state_dict": {}, "hyper_parameters": {"metric": data["metric"]}, "datamodule_hyper_parameters": data}, path
    )
    for command in ("fit", "test"):
        with pytest.raises(
            SystemExit,
            match=rf"{command}: --ckpt_path {path}: made with data.{key} {saved!r}, the "
            rf"config has data.{key} .*set --data.{key} {saved}",
        ):
            main(
                [
                    command,
                    "--config",
                    "tests/conf/tiny_upnet.yaml",
                    "--data.root",
                    str(tiny_dataset),
                    f"--trainer.default_root_dir={tmp_path / 'run'}",
                    "--ckpt_path",
                    str(path),
                ]
            )
    assert not (tmp_path / "run").exists()


def test_exported_weights_load_as_the_same_model_a_third_of_the_size(crafted, tiny_dataset, tmp_path):
    """``export``: the model alone (what a result keeps with it); the same UMaps to the bit, no optimizer state."""
    from pun_lightning.app.parts import load_model_umaps
    from pun_lightning.app.train import main as train
    from pun_lightning.formats.checkpoints import WEIGHTS_KEYS, main

    callbacks = [{"class_path": "lightning.pytorch.callbacks.ModelCheckpoint", "init_args": {"save_last": True}}]
    fit = ["fit", "--config", "tests/conf/tiny_upnet.yaml", "--data.root", str(tiny_dataset)]
    train([*fit, f"--trainer.default_root_dir={tmp_path / 'fit'}", f"--trainer.callbacks={json.dumps(callbacks)}"])
    full, weights = tmp_path / "fit" / "checkpoints" / "last.ckpt", tmp_path / "kept" / "upnet.ckpt"
    assert main(["export", str(full), str(weights)]) == 0
    saved, whole = read_checkpoint(weights), read_checkpoint(full)
    assert set(saved) == set(WEIGHTS_KEYS) and "optimizer_states" in whole
    assert weights.stat().st_size < 0.5 * full.stat().st_size
    images = torch.rand(3, 3, 32, 32)
    a, b = load_model_umaps(full).model, load_model_umaps(weights).model
    with torch.no_grad():
        assert torch.equal(a(images), b(images))
    path, witness = crafted  # what it reads is read without running code, as every loader
    with pytest.raises(SystemExit, match=rf"export: --ckpt {path}: {REFUSED}"):
        main(["export", str(path), str(tmp_path / "never.ckpt")])
    assert not witness.exists() and not (tmp_path / "never.ckpt").exists()


def test_an_hpc_resume_is_checked_like_any_checkpoint(tiny_dataset, tmp_path, monkeypatch):
    """``--ckpt_path hpc`` and a requeued Slurm job's own resume (no ``--ckpt_path``) read Lightning's
    ``hpc_ckpt_<n>.ckpt``: an MSE one resumed a PSNR fit, exit 0, and the new checkpoint carried MSE."""
    from pun_lightning.app.cli import main

    root = tmp_path / "run"
    root.mkdir()
    data = {"metric": "mse", "nside": 2, "image_size": 32}
    for version in (1, 3):  # the highest is the one resumed
        torch.save({"state_dict": {}, "hyper_parameters": {"metric": "mse"}, "datamodule_hyper_parameters": data},
                   root / f"hpc_ckpt_{version}.ckpt")  # fmt: skip
    args = ["fit", "--config", "tests/conf/tiny_upnet.yaml", "--data.root", str(tiny_dataset),
            f"--trainer.default_root_dir={root}"]  # fmt: skip
    refused = rf"fit: --ckpt_path {root / 'hpc_ckpt_3.ckpt'}: made with data.metric 'mse', the config has data.metric"
    with pytest.raises(SystemExit, match=refused):
        main([*args, "--ckpt_path", "hpc"])
    monkeypatch.setenv("SLURM_NTASKS", "1")  # what Lightning's SLURMEnvironment.detect reads
    monkeypatch.setenv("SLURM_JOB_NAME", "upnet")
    with pytest.raises(SystemExit, match=refused):
        main(args)
    assert sorted(path.name for path in root.iterdir()) == ["hpc_ckpt_1.ckpt", "hpc_ckpt_3.ckpt"]  # no config.yaml
    empty = tmp_path / "empty"  # no hpc checkpoint: Lightning refused it after writing config.yaml there
    with pytest.raises(SystemExit, match=rf"fit: --ckpt_path hpc: no hpc_ckpt_<n>\.ckpt in {empty} "):
        main([*args[:-1], f"--trainer.default_root_dir={empty}", "--ckpt_path", "hpc"])
    assert not empty.exists()


def test_a_checkpoint_that_would_call_os_system_is_refused_naming_the_global(tmp_path):
    """torch words this refusal otherwise ("unsupported GLOBAL posix.system whose module posix is
    blocked"): it was reported as an unreadable file with torch's advice to load it unsafely."""
    import os

    class System:
        def __reduce__(self):
            return os.system, ("true",)

    path = tmp_path / "system.ckpt"
    torch.save({"state_dict": {}, "hyper_parameters": {"metric": System()}}, path)
    with pytest.raises(CheckpointError, match=rf"--ckpt {path}: refused: it names (posix|nt)\.system, ") as error:
        load_torch_file(path)
    assert "weights_only` set to `False`" not in str(error.value)
