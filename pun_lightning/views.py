"""``Views``: the one container for rendered views of an object, used by every layer.

A Blender render (``data_gen.render``), a view bank (``pun_lightning.formats.banks``), the input of
single-view synthesis (``data_gen.synthesize``), what an environment returns to a selector
(``pun_lightning.avs``) and what a reconstruction backbone is fitted on are all ``Views``.

Frames and units are those of ``pun_lightning.geometry.cameras``: OpenGL/Blender camera-to-world
poses (the camera looks down its −Z, +Y up), pinhole intrinsics in pixels, depth in scene units
along the camera's −Z. Colour is straight (not premultiplied by alpha), in the colour space of the
render (sRGB by default: ``RenderSettings.color_space``).

UPNet's input is made here, once, for training and selection alike: ``upnet_image`` turns a
render's float RGBA into the 8-bit composite on white (the pixels of a NUM sample's ``input.png``),
a ``Views`` carries it as ``image`` from the moment it is rendered (a view bank stores it), and
``InputTransform`` turns a batch of them, channels first (``channels_first``), into the ViT's input on
the model's device: in training, validation, test and ``predict`` (``NUMDataModule.on_after_batch_transfer``),
in selection and ``next-view`` (``ModelUMaps``).
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import numpy as np
from PIL import Image

if TYPE_CHECKING:  # torch loads where a tensor is made (the functions below), not here
    import torch


@dataclasses.dataclass(frozen=True)
class Views:
    """Rendered views of one object.

    Attributes:
        c2w: (N, 4, 4) float64 camera-to-world poses.
        rgba: (N, H, W, 4) float32 straight colour and alpha in [0, 1].
        depth: (N, H, W) float32 depth along the camera's −Z, ``inf`` on the background.
        intrinsics: (3, 3) float64 pinhole ``K`` in pixels, shared by all views.
        image: (N, H, W, 3) uint8 UPNet's input, ``upnet_image(rgba)`` of the render (made from
            ``rgba`` when not given; a view bank, whose ``rgba`` is 8-bit, gives the one it stored).
    """

    c2w: np.ndarray
    rgba: np.ndarray
    depth: np.ndarray
    intrinsics: np.ndarray
    image: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.image is None:
            object.__setattr__(self, "image", upnet_image(self.rgba))
        elif self.image.shape != (*self.rgba.shape[:-1], 3) or self.image.dtype != np.uint8:
            raise ValueError(f"Views: image must be uint8 {(*self.rgba.shape[:-1], 3)}, got {self.image.dtype} "
                             f"{self.image.shape}")  # fmt: skip

    def __len__(self) -> int:
        return len(self.c2w)

    @property
    def directions(self) -> np.ndarray:
        """(N, 3) unit directions from the object centre to the cameras."""
        centres = self.c2w[:, :3, 3]
        return centres / np.linalg.norm(centres, axis=-1, keepdims=True)

    @property
    def on_white(self) -> np.ndarray:
        """(N, H, W, 3) float32 colour composited on white, ``rgb·α + (1 − α)`` (``composite_on_white``)."""
        return composite_on_white(self.rgba)

    @property
    def mask(self) -> np.ndarray:
        """(N, H, W) bool object mask, ``α ≥ 0.5``."""
        return self.rgba[..., 3] >= 0.5

    @property
    def resolution_px(self) -> int:
        return int(self.rgba.shape[2])

    def __getitem__(self, index) -> Views:
        """The views at ``index`` (an int, a slice or an index array), always as a batch."""
        index = np.atleast_1d(np.arange(len(self))[index])
        return Views(self.c2w[index], self.rgba[index], self.depth[index], self.intrinsics, self.image[index])

    @staticmethod
    def concatenate(parts: list[Views]) -> Views:
        if not parts:
            raise ValueError("no views to concatenate")
        return Views(
            np.concatenate([p.c2w for p in parts]),
            np.concatenate([p.rgba for p in parts]),
            np.concatenate([p.depth for p in parts]),
            parts[0].intrinsics,
            np.concatenate([p.image for p in parts]),
        )


def composite_on_white(rgba: np.ndarray) -> np.ndarray:
    """(..., 4) straight RGBA → (..., 3) float32 ``rgb·α + (1 − α)``: the object on the white background."""
    alpha = rgba[..., 3:4]
    return (rgba[..., :3] * alpha + (1.0 - alpha)).astype(np.float32)


def to_uint8(values: np.ndarray) -> np.ndarray:
    """[0, 1] floats → 8-bit values (round to nearest), as banks, PNG exports and UPNet's input use."""
    return np.clip(np.rint(np.asarray(values) * 255.0), 0, 255).astype(np.uint8)


def upnet_image(rgba: np.ndarray) -> np.ndarray:
    """(..., 4) float straight RGBA → (..., 3) uint8: UPNet's input, the 8-bit composite on white.

    Made from the render's float colour and alpha: compositing an already 8-bit RGBA and rounding
    again can move edge pixels by a level.
    """
    return to_uint8(composite_on_white(np.asarray(rgba, np.float32)))


#: PIL modes of more than 8 bits of grey: scaled by their range, not clipped (``image_pixels``).
HIGH_BIT_GREY_MODES = ("I;16", "I;16B", "I;16L", "I", "F")


def image_pixels(image: Image.Image) -> np.ndarray:
    """A PIL image → (H, W, 3) uint8 RGB or (H, W, 4) uint8 straight RGBA (when it has alpha: RGBA, LA,
    PA, P with transparency), whatever its mode and bit depth: 16- and 32-bit greyscale are scaled by
    their full range (PIL's own conversion clips them to white), CMYK and the rest go through PIL's
    conversion to RGB. ``predict`` and ``next-view`` read files through it."""
    if image.mode in HIGH_BIT_GREY_MODES:
        values = np.asarray(image, np.float64)
        top = 65535.0 if image.mode.startswith("I;16") else max(float(values.max()), 1.0)
        grey = np.clip(np.rint(values / top * 255.0), 0, 255).astype(np.uint8)
        return np.repeat(grey[..., None], 3, axis=-1)
    if image.mode in ("RGBA", "LA", "PA") or (image.mode == "P" and "transparency" in image.info):
        return np.asarray(image.convert("RGBA"))
    return np.asarray(image.convert("RGB"))


def channels_first(images: np.ndarray) -> torch.Tensor:
    """(H, W, 3) or (N, H, W, 3) uint8 UPNet images → (3, H, W) or (N, 3, H, W) uint8 tensors: the layout
    the loaders collate and ``InputTransform`` takes."""
    import torch  # deferred, as in InputTransform

    array = np.asarray(images)
    pixels = torch.from_numpy(array if array.flags.writeable else array.copy())  # PIL's arrays are read-only
    if pixels.dtype != torch.uint8 or pixels.shape[-1] != 3 or pixels.ndim not in (3, 4):
        raise ValueError(f"UPNet images must be (..., H, W, 3) uint8, got {tuple(pixels.shape)} {pixels.dtype}")
    return pixels.movedim(-1, -3).contiguous()


#: The resampling modes of timm's data configs that ``InputTransform`` runs (``interpolate`` names).
INTERPOLATIONS = ("bicubic", "bilinear")


@dataclasses.dataclass(frozen=True)
class InputTransform:
    """UPNet's image transform as batched tensor operations, on whatever device the pixels are on.

    (N, 3, H, W) uint8 pixels (``channels_first`` of ``Views.image``: what the loaders collate) →
    (N, 3, crop_px, crop_px) float32, the ViT's input. timm's evaluation transform
    (``create_transform(is_training=False)``, built from the backbone's data config by
    ``NUMDataModule.input_transform``), step for step: the shorter side resized to ``resize_px``
    (``interpolate`` with ``antialias=True``, whose bicubic kernel is PIL's, a = −0.5) in PIL's two
    passes, width then height, each clipped to [0, 255] and rounded as PIL's 8-bit result is; a centre
    crop of ``crop_px`` (torchvision's rounding); then ``(x / 255 − mean) / std``. An axis already at
    its size is not resampled, so a transform that only normalises (the quickstart's 64 px) gives
    PIL's tensor bit for bit; a resize matches PIL's pixels but for rounding (at most 2 levels, on under 1 % of
    the pixels of noise images; docs/training.md,
    "Transforms on the device", has the figures). timm's own GPU prefetcher moves the normalisation to
    the device in the same way.
    """

    resize_px: int
    crop_px: int
    mean: tuple[float, float, float] = (0.5, 0.5, 0.5)
    std: tuple[float, float, float] = (0.5, 0.5, 0.5)
    interpolation: str = "bicubic"

    def __post_init__(self) -> None:
        if self.interpolation not in INTERPOLATIONS:
            raise ValueError(f"InputTransform: interpolation {self.interpolation!r} is not one of {INTERPOLATIONS}")
        if not 0 < self.crop_px <= self.resize_px:
            raise ValueError(f"InputTransform: crop_px={self.crop_px} must be in (0, resize_px={self.resize_px}]")
        if len(self.mean) != 3 or len(self.std) != 3 or min(self.std) <= 0:
            raise ValueError(f"InputTransform: mean {self.mean} and std {self.std} need 3 values, std > 0")

    def resized_shape(self, height: int, width: int) -> tuple[int, int]:
        """The size after the resize: the shorter side ``resize_px``, the longer one scaled and truncated
        (torchvision's ``Resize(int)``)."""
        if height <= width:
            return self.resize_px, int(self.resize_px * width / height)
        return int(self.resize_px * height / width), self.resize_px

    def __call__(self, pixels: torch.Tensor) -> torch.Tensor:
        import torch  # deferred: Views and the image functions here serve commands that never load torch

        if pixels.dtype != torch.uint8 or pixels.ndim != 4 or pixels.shape[1] != 3:
            got = f"{tuple(pixels.shape)} {pixels.dtype}"
            raise ValueError(f"InputTransform: expected (N, 3, H, W) uint8 pixels, got {got}")
        images = pixels.float()
        height, width = images.shape[-2:]
        size = self.resized_shape(height, width)
        # PIL's order, one axis at a time (width first), each pass's result clipped and rounded to 8 bits as
        # PIL stores it; an axis already at its size is not resampled
        for shape, changes in (((height, size[1]), size[1] != width), (size, size[0] != height)):
            if changes:
                resized = torch.nn.functional.interpolate(images, size=shape, mode=self.interpolation, antialias=True)
                images = resized.clamp_(0.0, 255.0).round_()
        top = round((size[0] - self.crop_px) / 2.0)  # Python's rounding, as torchvision's CenterCrop
        left = round((size[1] - self.crop_px) / 2.0)
        images = images[..., top : top + self.crop_px, left : left + self.crop_px]
        mean = torch.tensor(self.mean, device=images.device).view(1, 3, 1, 1)
        std = torch.tensor(self.std, device=images.device).view(1, 3, 1, 1)
        return images.div(255.0).sub_(mean).div_(std)  # ToTensor, then Normalize, as torchvision does

    def single(self, image: np.ndarray) -> torch.Tensor:
        """One (H, W, 3) uint8 image → its (3, h, w) input (a folder of images of different sizes)."""
        return self(channels_first(image)[None])[0]
