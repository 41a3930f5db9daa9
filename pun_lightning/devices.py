"""Where the tensors run: a device that is asked for is used or refused in one line, never replaced.

A config that names ``cuda`` (``trainer.accelerator: gpu``, ``radiance_field.device: cuda``) on a
machine where torch sees no GPU stops before any work, with why (a CPU-only torch build, no driver,
a driver older than the build's CUDA) and the key that asked. Nothing falls back to the CPU in
silence: a GPU run that took a CPU's hours would be the first sign otherwise.

``describe`` is what ``benchmarks/gpu_first_run.py`` prints first: the torch build, the device, its
driver and what precisions it runs fast (TF32 and bf16 from compute capability 8.0, Ampere).
"""

from __future__ import annotations

import subprocess
from typing import Any

import torch

#: ``trainer.accelerator`` values that need a CUDA device (Lightning's names for it).
CUDA_ACCELERATORS = ("gpu", "cuda")


class DeviceError(ValueError):
    """A device was asked for that this machine cannot give."""


def cuda_problem() -> str | None:
    """Why this process cannot use CUDA, in one clause; None when it can."""
    if torch.version.cuda is None:
        return f"this torch ({torch.__version__}) is a CPU-only build; install a CUDA build of torch"
    if not torch.cuda.is_available():
        driver = driver_version()
        found = f"the NVIDIA driver is {driver}" if driver else "nvidia-smi finds no NVIDIA driver"
        return (f"torch {torch.__version__} (built for CUDA {torch.version.cuda}) sees no GPU: {found} "
                "(a driver older than the build's CUDA hides the GPU from torch)")  # fmt: skip
    return None


def require_device(device: str | torch.device, key: str) -> torch.device:
    """``device`` as a ``torch.device``, or ``DeviceError`` naming ``key`` when this machine has no such device."""
    try:
        resolved = torch.device(device)
    except (RuntimeError, TypeError) as error:
        raise DeviceError(f"{key}: {device!r} is not a torch device ({error})") from None
    if resolved.type == "cuda":
        problem = cuda_problem()
        if problem is not None:
            raise DeviceError(f"{key}: {device} was asked for, but {problem}")
        count = torch.cuda.device_count()
        if resolved.index is not None and resolved.index >= count:
            raise DeviceError(f"{key}: {device} was asked for, but this machine has {count} CUDA device(s)")
    elif resolved.type == "mps" and not torch.backends.mps.is_available():
        raise DeviceError(f"{key}: {device} was asked for, but torch finds no Apple GPU (MPS) here")
    elif resolved.type not in ("cpu", "cuda", "mps"):
        raise DeviceError(f"{key}: {device!r}: pun-lightning runs on cpu, cuda or mps")
    return resolved


def require_accelerator(accelerator: Any, key: str = "trainer.accelerator") -> None:
    """Refuse a Lightning accelerator that needs CUDA (``gpu``, ``cuda``) where there is none.

    (Lightning's own refusal is a traceback ending in "No supported gpu backend found!", with no reason.)"""
    if isinstance(accelerator, str) and accelerator.lower() in CUDA_ACCELERATORS:
        problem = cuda_problem()
        if problem is not None:
            raise DeviceError(f"{key}: {accelerator} was asked for, but {problem}; on a CPU machine run "
                              f"with --{key} cpu (the paper's settings then take days)")  # fmt: skip


def driver_version() -> str | None:
    """The NVIDIA driver's version, as nvidia-smi reports it (None without a driver)."""
    try:
        out = subprocess.run(["nvidia-smi", "--query-gpu=driver_version", "--format=csv,noheader"],
                             capture_output=True, text=True, timeout=30, check=True).stdout  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return None
    return out.strip().splitlines()[0] if out.strip() else None


def describe() -> dict[str, Any]:
    """What this machine offers torch: the build, the GPU, its driver and the fast precisions it has."""
    facts: dict[str, Any] = {"torch": torch.__version__, "cuda_build": torch.version.cuda,
                             "cpu_threads": torch.get_num_threads(), "problem": cuda_problem()}  # fmt: skip
    if facts["problem"] is None:
        index = torch.cuda.current_device()
        capability = torch.cuda.get_device_capability(index)
        facts.update(
            gpu=torch.cuda.get_device_name(index),
            gpus=torch.cuda.device_count(),
            memory_gib=round(torch.cuda.get_device_properties(index).total_memory / 2**30, 1),
            capability=f"{capability[0]}.{capability[1]}",
            driver=driver_version(),
            tf32=capability >= (8, 0),
            bf16=torch.cuda.is_bf16_supported(),
        )
    return facts
