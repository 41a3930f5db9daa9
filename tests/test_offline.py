"""A machine without the network: pretrained weights from a local file, and every reload, download nothing.

``no_network`` blocks every socket of this process (and points the hub caches at an empty folder), so
a download attempt fails the test at once, naming the host, and is recorded. The first test shows the block
catches timm's own download; the others run the project's paths through it.
"""

from __future__ import annotations

import socket
from pathlib import Path

import pytest
import timm
import torch

from pun_lightning.app.parts import load_model_umaps
from pun_lightning.app.train import main
from pun_lightning.training import UPNet

REPO = Path(__file__).resolve().parents[1]
TINY = str(REPO / "tests" / "conf" / "tiny_upnet.yaml")
BACKBONE = "vit_tiny_patch16_224"
KWARGS = {"patch_size": 8, "depth": 2, "embed_dim": 32, "num_heads": 2, "img_size": 32}  # tests/conf/tiny_upnet.yaml


class NetworkBlocked(BaseException):
    """A connection was tried while the network is blocked. Not an ``Exception``: no HTTP client wraps it
    or retries it (huggingface_hub retries an ``OSError`` for 45 s), so the attempt fails the test at once."""


@pytest.fixture
def no_network(monkeypatch, tmp_path):
    """Sockets refuse to connect or resolve (each attempt is recorded); the hub caches are empty."""
    attempts: list[str] = []

    def refuse(*args, **kwargs):
        attempts.append(repr(args[1:] or args)[:120])
        raise NetworkBlocked(f"network blocked in this test: {args[1:] or args}")

    monkeypatch.setattr(socket.socket, "connect", refuse)
    monkeypatch.setattr(socket.socket, "connect_ex", refuse)
    monkeypatch.setattr(socket, "create_connection", refuse)
    monkeypatch.setattr(socket, "getaddrinfo", refuse)
    for variable in ("HF_HOME", "HF_HUB_CACHE", "HUGGINGFACE_HUB_CACHE", "TORCH_HOME", "XDG_CACHE_HOME"):
        monkeypatch.setenv(variable, str(tmp_path / "empty-cache"))
    monkeypatch.delenv("HF_HUB_OFFLINE", raising=False)
    return attempts


@pytest.fixture
def backbone_file(tmp_path):
    """A local weights file for the tiny backbone (what a user copies from a machine with the network)."""
    path = tmp_path / "vit-tiny-weights.pth"
    torch.manual_seed(3)
    torch.save(timm.create_model(BACKBONE, num_classes=0, **KWARGS).state_dict(), path)
    return path


def test_the_block_catches_a_download(no_network):
    """Without the block this would download timm's weights: the test below could not pass by luck."""
    with pytest.raises(NetworkBlocked):
        timm.create_model(BACKBONE, pretrained=True, num_classes=4, **KWARGS)
    assert no_network, "timm's pretrained download did not reach the network"


def test_pretrained_weights_from_a_local_file_download_nothing(no_network, backbone_file):
    model = UPNet(backbone=BACKBONE, num_anchors=48, pretrained=True, pretrained_path=str(backbone_file),
                  backbone_kwargs=KWARGS)  # fmt: skip
    saved = torch.load(backbone_file, weights_only=True)
    weights = model.net.state_dict()
    assert all(torch.equal(weights[key], value) for key, value in saved.items() if not key.startswith("head"))
    assert not no_network


def test_a_fit_and_every_reload_run_without_the_network(no_network, backbone_file, tiny_dataset, tmp_path):
    """Fit from the local file; then remove it, and test, resume and select from the checkpoint: the
    checkpoint's hyperparameters still say ``pretrained: true`` with that path, and nothing is fetched."""
    common = ["--config", TINY, "--data.root", str(tiny_dataset), "--model.pretrained=true",
              f"--model.pretrained_path={backbone_file}", f"--trainer.default_root_dir={tmp_path}"]  # fmt: skip
    fitted = main(["fit", *common, "--trainer.max_steps=2", "--trainer.limit_val_batches=1"])
    checkpoint = tmp_path / "model.ckpt"
    fitted.trainer.save_checkpoint(checkpoint)
    saved = torch.load(checkpoint, weights_only=True)
    assert saved["hyper_parameters"]["pretrained"] is True
    assert saved["hyper_parameters"]["pretrained_path"] == str(backbone_file)
    backbone_file.unlink()  # a reload must not need it

    tested = main(["test", *common, "--ckpt_path", str(checkpoint)])
    assert torch.isfinite(tested.trainer.callback_metrics["test/rmse"])
    resumed = main(["fit", *common, "--ckpt_path", str(checkpoint), "--trainer.max_epochs=3",
                    "--trainer.max_steps=5", "--trainer.limit_val_batches=1"])  # fmt: skip
    assert resumed.trainer.global_step == 5
    umaps = load_model_umaps(checkpoint)
    assert umaps.model.hparams.pretrained is True  # the checkpoint's record, though it was built without
    state = umaps.model.state_dict()
    assert all(torch.equal(state[key], value) for key, value in saved["state_dict"].items())
    assert not no_network, no_network
