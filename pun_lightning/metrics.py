"""Image-comparison metrics: the values of uncertainty maps and of the evaluation, and their directions.

The one home of metric names and directions (PROTOCOL §2): values are stored raw, never inverted.
High PSNR/SSIM mean a view is well predicted (low uncertainty); high MSE/LPIPS mean it is poorly
predicted (high uncertainty). Code that ranks views by uncertainty asks ``uncertainty_sign``.

``ImageMetrics`` computes all of them per image pair with torchmetrics: PSNR (dB, data range 1,
``−10·log10(MSE)``), SSIM (11×11 Gaussian window, σ 1.5), MSE (RGB in [0, 1]) and LPIPS (VGG).
LPIPS needs backbone weights that cannot be downloaded here: pass a local file, or go without LPIPS
(``available`` then omits it and ``lpips_unavailable_reason`` says why). It never falls back to zeros
and never tries a download.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import torch
from torchmetrics.functional.image import structural_similarity_index_measure

#: Every metric a UMap can hold, in storage order.
METRICS: tuple[str, ...] = ("psnr", "ssim", "mse", "lpips")
#: True where a higher value means the view is better predicted (less uncertain).
HIGHER_IS_CERTAIN: dict[str, bool] = {"psnr": True, "ssim": True, "mse": False, "lpips": False}
#: Units, for axis labels and docs.
UNITS: dict[str, str] = {"psnr": "dB", "ssim": "", "mse": "", "lpips": ""}


def check_metric(name: str) -> str:
    """``name`` if it is a known metric, else a ValueError listing the known ones."""
    if name not in HIGHER_IS_CERTAIN:
        raise ValueError(f"unknown metric {name!r}; expected one of {', '.join(METRICS)}")
    return name


def uncertainty_sign(name: str) -> float:
    """+1 where a higher value means more uncertain (MSE, LPIPS), −1 where it means less (PSNR, SSIM)."""
    return -1.0 if HIGHER_IS_CERTAIN[check_metric(name)] else 1.0


@dataclasses.dataclass
class ImageMetrics:
    """Per-pair image metrics on (N, H, W, 3) tensors in [0, 1].

    Args:
        lpips_weights: a local file with LPIPS-VGG weights: either a state dict of torchmetrics'
            LPIPS network (backbone and linear layers), or torchvision's ImageNet ``vgg16`` weights
            (``vgg16-397923af.pth``; the linear layers then come with torchmetrics). ``None``: no LPIPS.
        device: where to compute.
    """

    lpips_weights: str | Path | None = None
    device: str = "cpu"

    def __post_init__(self) -> None:
        self._lpips = None
        if self.lpips_weights is not None:
            self._lpips = load_lpips_vgg(self.lpips_weights).to(self.device)

    @property
    def available(self) -> tuple[str, ...]:
        """The metrics this instance computes."""
        return METRICS if self._lpips is not None else tuple(m for m in METRICS if m != "lpips")

    @property
    def lpips_unavailable_reason(self) -> str | None:
        """Why LPIPS is missing, or None when it is computed."""
        if self._lpips is not None:
            return None
        return "no LPIPS weights were configured (lpips_weights: a local file); LPIPS is left out, not zeroed"

    @torch.no_grad()
    def __call__(self, prediction: torch.Tensor, target: torch.Tensor) -> dict[str, torch.Tensor]:
        """(N, H, W, 3) predictions and targets → {metric: (N,) values}."""
        if prediction.shape != target.shape or prediction.shape[-1] != 3:
            shapes = f"{tuple(prediction.shape)} and {tuple(target.shape)}"
            raise ValueError(f"expected two (N, H, W, 3) tensors of one shape, got {shapes}")
        prediction = prediction.to(self.device, torch.float32).permute(0, 3, 1, 2).clamp(0, 1)
        target = target.to(self.device, torch.float32).permute(0, 3, 1, 2).clamp(0, 1)
        mse = (prediction - target).square().mean(dim=(1, 2, 3))
        values = {
            "psnr": -10.0 * torch.log10(mse.clamp_min(1e-10)),  # identical images: 100 dB, not inf
            "ssim": structural_similarity_index_measure(
                prediction, target, gaussian_kernel=True, sigma=1.5, kernel_size=11, data_range=1.0, reduction="none"
            ),
            "mse": mse,
        }
        if self._lpips is not None:
            values["lpips"] = self._lpips(prediction, target, normalize=True).reshape(-1)
        return {name: value.float().cpu() for name, value in values.items()}


def load_lpips_vgg(path: str | Path) -> torch.nn.Module:
    """torchmetrics' LPIPS-VGG network with weights from a local file (see ``ImageMetrics``)."""
    from torchmetrics.functional.image.lpips import _LPIPS

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"lpips_weights: {path} does not exist")
    state = torch.load(path, map_location="cpu", weights_only=True)
    if not isinstance(state, dict):
        raise ValueError(f"lpips_weights: {path} does not hold a state dict")
    # A random backbone (no download), the linear layers shipped with torchmetrics, then the file.
    network = _LPIPS(pretrained=True, net="vgg", pnet_rand=True)
    if any(key.startswith("features.") for key in state):  # torchvision vgg16: map into the 5 slices
        slices = [(0, 4), (4, 9), (9, 16), (16, 23), (23, 30)]
        mapped = {}
        for key, value in state.items():
            if not key.startswith("features."):
                continue
            layer = int(key.split(".")[1])
            slice_number = next(i for i, (low, high) in enumerate(slices, start=1) if low <= layer < high)
            mapped[f"net.slice{slice_number}.{layer}.{key.split('.', 2)[2]}"] = value
        state = mapped
    missing, unexpected = network.load_state_dict(state, strict=False)
    backbone_missing = [key for key in missing if key.startswith("net.")]
    if backbone_missing or unexpected:
        raise ValueError(
            f"lpips_weights: {path} does not fit LPIPS-VGG: "
            f"missing {backbone_missing[:3]}…, unexpected {unexpected[:3]}…"
        )
    return network.eval()
