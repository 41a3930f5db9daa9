"""The GPU tier (``python -m pytest -m gpu``): UPNet at the paper's settings, the device-side input
transform and DDP with loader workers, on CUDA. On a machine without CUDA, ``-m gpu`` ends in one line
(tests/conftest.py); the radiance field's and a retraining baseline's CUDA tests are in
tests/avs/test_radiance_field.py.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import torch

from pun_lightning.app.train import main
from pun_lightning.training import NUMDataModule

REPO = Path(__file__).resolve().parents[1]
PAPER = str(REPO / "configs" / "upnet_paper.yaml")
TINY = str(REPO / "tests" / "conf" / "tiny_upnet.yaml")
#: The paper's config on the tiny shards: ViT-S/16 at 224 px, batch 32, its precision; no W&B run, no
#: timm download (the machine may have no network: the weights are random, the steps are the same).
PAPER_ON_TINY = ["--config", PAPER, "--model.pretrained=false", "--trainer.logger=false",
                 "--trainer.callbacks=[]", "--trainer.enable_checkpointing=false"]  # fmt: skip

pytestmark = pytest.mark.gpu


def test_upnet_trains_on_the_gpu_at_the_papers_settings(tiny_dataset, tmp_path):
    cli = main(["fit", *PAPER_ON_TINY, "--data.root", str(tiny_dataset), "--data.num_workers=2",
                "--trainer.max_steps=4", "--trainer.limit_val_batches=1",
                f"--trainer.default_root_dir={tmp_path}"])  # fmt: skip
    assert cli.trainer.state.finished and cli.trainer.global_step == 4
    assert cli.model.device.type == "cuda"
    assert torch.get_float32_matmul_precision() == "high"  # the config's TF32 matmuls
    assert cli.model.hparams.backbone == "vit_small_patch16_224" and cli.datamodule.hparams.batch_size == 32
    assert torch.isfinite(cli.trainer.callback_metrics["train/loss"])


def test_the_input_transform_runs_on_the_device_and_matches_the_cpu(tiny_dataset):
    data = NUMDataModule(str(tiny_dataset), backbone="vit_small_patch16_224", batch_size=8, num_workers=0)
    batch = next(iter(data.val_dataloader()))
    assert batch["image"].dtype == torch.uint8
    on_cpu = data.on_after_batch_transfer({"image": batch["image"].clone()}, 0)["image"]
    on_gpu = data.on_after_batch_transfer({"image": batch["image"].cuda()}, 0)["image"]
    assert on_gpu.device.type == "cuda" and on_gpu.shape == (len(batch["image"]), 3, 224, 224)
    torch.testing.assert_close(on_gpu.cpu(), on_cpu, atol=2e-2, rtol=0)  # bicubic resampling, two libraries


@pytest.mark.skipif(torch.cuda.device_count() < 2, reason="two-process DDP needs two GPUs (NCCL: one rank each)")
def test_ddp_on_two_gpus_with_loader_workers(make_tiny_dataset, tmp_path):
    """Two ranks, two workers each (four train shards, one per worker): the run finishes."""
    data = make_tiny_dataset(tmp_path / "data", {"train": 8, "val": 2, "test": 2, "heldout": 2})
    result = subprocess.run(
        [sys.executable, "-m", "pun_lightning", "fit", "--config", TINY, "--data.root", str(data),
         "--trainer.accelerator=gpu", "--trainer.devices=2", "--trainer.strategy=ddp", "--data.num_workers=2",
         "--trainer.max_steps=3", "--trainer.limit_val_batches=1", f"--trainer.default_root_dir={tmp_path}"],
        capture_output=True, text=True, timeout=600, cwd=REPO,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr[-3000:]
