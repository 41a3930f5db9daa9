"""Renderer settings, importable without bpy (configs are parsed before Blender starts)."""

from __future__ import annotations

import dataclasses
from typing import Literal

from pun_lightning.geometry import DEFAULT_FOV_DEG

#: Lighting presets (PROTOCOL §5 for ``num_light``). Every preset has a uniform white environment.
LIGHTING_PRESETS: dict[str, str] = {
    "default": "uniform white environment (strength 0.6) plus a sun key light (strength 2.5) from upper front right",
    "num_light": "the default plus the NUM-light variant's 1000 W white point light at (2, -2, 3)",
}


class RenderDeviceError(ValueError):
    """A render device was asked for that Cycles cannot find (never a silent fall back to the CPU)."""


@dataclasses.dataclass(frozen=True)
class RenderSettings:
    """Renderer settings; every field is a config key.

    Attributes:
        resolution_px: width = height of the square images.
        samples: Cycles samples per pixel.
        fov_deg: full field of view across the image.
        device: ``CPU``, or ``GPU`` (CUDA/OptiX/HIP/Metal; an error when none is available).
        lighting: a ``LIGHTING_PRESETS`` name.
        color_space: ``srgb`` or ``linear`` colour in the returned images.
        threads: CPU render threads (0: all cores).
        denoise: run Cycles' denoiser (off by default: it costs more than the render at small sizes).
    """

    resolution_px: int = 64
    samples: int = 16
    fov_deg: float = DEFAULT_FOV_DEG
    device: Literal["CPU", "GPU"] = "CPU"
    lighting: str = "default"
    color_space: Literal["srgb", "linear"] = "srgb"
    threads: int = 0
    denoise: bool = False

    def __post_init__(self) -> None:
        if self.lighting not in LIGHTING_PRESETS:
            raise ValueError(f"lighting: unknown preset {self.lighting!r}; known: {', '.join(LIGHTING_PRESETS)}")
        if self.color_space not in ("srgb", "linear"):
            raise ValueError(f"color_space must be 'srgb' or 'linear', got {self.color_space!r}")
        if self.device not in ("CPU", "GPU"):
            raise ValueError(f"device must be 'CPU' or 'GPU', got {self.device!r}")
        if self.resolution_px < 1 or self.samples < 1:
            raise ValueError(f"resolution_px and samples must be positive, got {self.resolution_px}, {self.samples}")
