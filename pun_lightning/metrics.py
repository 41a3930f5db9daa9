"""Image-comparison metrics: the values of uncertainty maps and of the evaluation, and their directions.

The one home of metric names and directions (PROTOCOL §2): values are stored raw, never inverted.
High PSNR/SSIM mean a view is well predicted (low uncertainty); high MSE/LPIPS mean it is poorly
predicted (high uncertainty). Code that ranks views by uncertainty asks ``uncertainty_sign``.

``ImageMetrics`` computes all of them per image pair with torchmetrics: PSNR (dB, data range 1,
``−10·log10(MSE)``), SSIM (11×11 Gaussian window, σ 1.5), MSE (RGB in [0, 1]) and LPIPS (VGG, as
in the reference's labels; AlexNet, as in its evaluation, is the extra ``lpips_alex``).
LPIPS needs backbone weights that cannot be downloaded here: pass a local file, or go without LPIPS
(``available`` then omits it and ``lpips_unavailable_reason`` says why). It never falls back to zeros
and never tries a download.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import torch

from pun_lightning.formats.checkpoints import load_torch_file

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
        lpips_alex_weights: a local file with LPIPS-AlexNet weights (``load_lpips``): adds
            ``lpips_alex``, the LPIPS of the reference's evaluation (the labels use VGG). An evaluation
            value only, never a UMap metric.
        device: where to compute.
    """

    lpips_weights: str | Path | None = None
    lpips_alex_weights: str | Path | None = None
    device: str = "cpu"

    def __post_init__(self) -> None:
        self._lpips = self._lpips_alex = None
        if self.lpips_weights is not None:
            self._lpips = load_lpips_vgg(self.lpips_weights).to(self.device)
        if self.lpips_alex_weights is not None:
            self._lpips_alex = load_lpips(self.lpips_alex_weights, "alex").to(self.device)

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
        # deferred: torchmetrics (with torchvision) takes 6 s to import, which the commands' --help should not pay
        from torchmetrics.functional.image import structural_similarity_index_measure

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
        if self._lpips_alex is not None:
            values["lpips_alex"] = self._lpips_alex(prediction, target, normalize=True).reshape(-1)
        return {name: value.float().cpu() for name, value in values.items()}


#: A rendered pixel is part of the object's rendered silhouette when a channel is this far below white
#: (an 8-bit level): a reconstruction renders on white, so what is not white is what it put there.
SILHOUETTE_LEVEL = 1.0 / 255.0


def masked_psnr(prediction: torch.Tensor, target: torch.Tensor, target_alpha: torch.Tensor) -> torch.Tensor:
    """(N,) PSNR over the union of the true and the rendered silhouettes of each pair (dB, data range 1).

    ``prediction`` and ``target`` are (N, H, W, 3) on white in [0, 1], ``target_alpha`` (N, H, W). The
    true silhouette is where the target's alpha is above zero, the rendered one where the prediction is
    below white by more than ``SILHOUETTE_LEVEL`` in a channel. A whole-frame PSNR is mostly the white
    background a 64 px object sits on; this one is the object's, floaters included (they add to the
    rendered silhouette). A pair with an empty union (nothing true, nothing rendered) is NaN."""
    prediction, target = prediction.float().clamp(0, 1), target.float().clamp(0, 1)
    mask = (target_alpha.float() > 0) | ((1.0 - prediction).amax(dim=-1) > SILHOUETTE_LEVEL)
    squared = (prediction - target).square().mean(dim=-1)
    pixels = mask.sum(dim=(1, 2))
    mse = (squared * mask).sum(dim=(1, 2)) / pixels.clamp_min(1)
    psnr = -10.0 * torch.log10(mse.clamp_min(1e-10))
    return torch.where(pixels > 0, psnr, torch.full_like(psnr, float("nan")))


#: torchvision ``features`` layer ranges of the five LPIPS slices, per backbone.
_LPIPS_SLICES = {
    "vgg": [(0, 4), (4, 9), (9, 16), (16, 23), (23, 30)],
    "alex": [(0, 2), (2, 5), (5, 8), (8, 10), (10, 12)],
}
_TORCHVISION_FILES = {"vgg": "vgg16-397923af.pth", "alex": "alexnet-owt-7be5be79.pth"}


def load_lpips(path: str | Path, net: str = "vgg") -> torch.nn.Module:
    """torchmetrics' LPIPS network (``vgg`` or ``alex``) with weights from a local file: a state dict of
    that network (backbone and linear layers) or torchvision's ImageNet backbone weights
    (``vgg16-397923af.pth``, ``alexnet-owt-7be5be79.pth``; the linear layers then come with torchmetrics)."""
    from torchmetrics.functional.image.lpips import _LPIPS

    option = "lpips_weights" if net == "vgg" else "lpips_alex_weights"
    path = Path(path)
    state = load_torch_file(path, f"{option}:")
    if not isinstance(state, dict):
        raise ValueError(f"{option}: {path} does not hold a state dict")
    # A random backbone (no download), the linear layers shipped with torchmetrics, then the file.
    network = _LPIPS(pretrained=True, net=net, pnet_rand=True)
    if any(key.startswith("features.") for key in state):  # torchvision weights: map into the 5 slices
        mapped = {}
        for key, value in state.items():
            if not key.startswith("features."):
                continue
            layer = int(key.split(".")[1])
            slice_number = next(i for i, (low, high) in enumerate(_LPIPS_SLICES[net], start=1) if low <= layer < high)
            mapped[f"net.slice{slice_number}.{layer}.{key.split('.', 2)[2]}"] = value
        state = mapped
    does_not_fit = (f"{option}: {path} does not fit LPIPS-{net.upper() if net == 'vgg' else 'AlexNet'} "
                    f"({_TORCHVISION_FILES[net]} or an LPIPS state dict)")  # fmt: skip
    try:
        missing, unexpected = network.load_state_dict(state, strict=False)
    except RuntimeError as error:  # shapes of another network
        raise ValueError(f"{does_not_fit}: {str(error).splitlines()[-1].strip()}") from error
    backbone_missing = [key for key in missing if key.startswith("net.")]
    if backbone_missing or unexpected:
        raise ValueError(f"{does_not_fit}: missing {backbone_missing[:3]}…, unexpected {unexpected[:3]}…")
    return network.eval()


def load_lpips_vgg(path: str | Path) -> torch.nn.Module:
    """``load_lpips(path, "vgg")``: the LPIPS of the NUM labels."""
    return load_lpips(path, "vgg")
