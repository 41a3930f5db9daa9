"""A device that is asked for is used or refused in one line (``pun_lightning.devices``), never replaced.

On a machine without a GPU these check the refusals; on one with a GPU they are skipped, and the
``gpu`` tier (tests/test_gpu.py) runs the same configs there.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import torch

from pun_lightning.devices import DeviceError, describe, require_device

REPO = Path(__file__).resolve().parents[1]
needs_no_gpu = pytest.mark.skipif(torch.cuda.is_available(), reason="this machine has a GPU: the gpu tier runs it")


def _one_line(result: subprocess.CompletedProcess, start: str) -> str:
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.returncode != 0
    assert len(lines) == 1 and "Traceback" not in result.stderr, result.stderr
    assert lines[0].startswith(start), lines[0]
    return lines[0]


@needs_no_gpu
def test_require_device_names_the_key_and_the_reason():
    assert require_device("cpu", "x") == torch.device("cpu")
    with pytest.raises(DeviceError, match=r"^radiance_field.device: cuda:1 was asked for, but torch .* sees no GPU"):
        require_device("cuda:1", "radiance_field.device")
    with pytest.raises(DeviceError, match=r"^k: 'tpu' is not a torch device"):
        require_device("tpu", "k")
    facts = describe()
    assert facts["problem"] and facts["torch"] == torch.__version__ and "gpu" not in facts


@needs_no_gpu
def test_a_gpu_config_on_a_machine_without_one_stops_in_one_line(tiny_dataset, tmp_path):
    """The paper's config asks for a GPU: without one, `fit` says why in one line and exits non-zero."""
    result = subprocess.run(
        [sys.executable, "-m", "pun_lightning", "fit", "--config", str(REPO / "configs" / "upnet_paper.yaml"),
         "--data.root", str(tiny_dataset), f"--trainer.default_root_dir={tmp_path}"],
        capture_output=True, text=True, cwd=tmp_path, timeout=300,
    )  # fmt: skip
    assert result.returncode != 0
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in result.stderr, result.stderr
    assert (
        lines[0].startswith("fit: trainer.accelerator: gpu was asked for, but ")
        and "--trainer.accelerator cpu" in lines[0]
    )


@needs_no_gpu
def test_the_papers_evaluation_on_a_machine_without_a_gpu_stops_in_one_line_and_writes_nothing(tmp_path):
    out = tmp_path / "paper"
    result = subprocess.run([sys.executable, "-m", "pun_lightning", "evaluate", "--config",
                             str(REPO / "configs" / "avs" / "paper.yaml"), "--out_dir", str(out)],
                            capture_output=True, text=True, cwd=tmp_path, timeout=300)  # fmt: skip
    _one_line(result, "evaluate: radiance_field.device: cuda was asked for, but ")
    assert not out.exists()


@needs_no_gpu
@pytest.mark.blender
def test_a_gpu_render_without_one_stops_naming_the_device_and_writes_no_bank(tmp_path):
    out = tmp_path / "banks"
    result = subprocess.run([sys.executable, "-m", "data_gen", "bank", "--config",
                             str(REPO / "configs" / "bank" / "quickstart_test.yaml"), "--device", "GPU",
                             "--out_dir", str(out), "--progress", "false"],
                            capture_output=True, text=True, timeout=300)  # fmt: skip
    assert result.returncode != 0 and "Traceback" not in result.stderr, result.stderr
    last = result.stderr.strip().splitlines()[-1]  # Blender's own lines about CUDA and HIP come first
    assert last.startswith("data_gen: render device GPU was asked for, but Cycles finds no GPU"), last
    assert not list(out.glob("*/bank.json"))


def test_a_bank_rendered_on_one_device_is_reused_on_the_other(tmp_path):
    import json

    from data_gen.bank import _check_reusable
    from pun_lightning.formats.banks import BANK_JSON

    settings = {"seed": 0, "render": {"samples": 4, "device": "CPU"}}
    (tmp_path / BANK_JSON).write_text(json.dumps(settings))
    assert _check_reusable(tmp_path, {**settings, "render": {"samples": 4, "device": "GPU"}}, overwrite=False)
    from data_gen.shards import FolderInUseError

    with pytest.raises(FolderInUseError, match=r"keys \['render'\] differ"):
        _check_reusable(tmp_path, {**settings, "render": {"samples": 16, "device": "CPU"}}, overwrite=False)
