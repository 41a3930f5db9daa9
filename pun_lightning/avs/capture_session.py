"""Next-best-view for captured images: one selector driven step by step from outside.

``CaptureSession`` is what ``rollout`` does, with the observations coming from the user instead of an
environment: the user's pose is mapped into the model's frame (``pun_lightning.geometry.frames``),
the image is reframed to the training camera (``capture_views``), the selector observes it, and
``next_direction`` asks the selector to choose among this step's candidates. The candidates are the
ones ``rollout`` would draw for the same object name, seed and step
(``rollout.candidate_set``), so a session fed a view bank's images makes the same choices as
``select`` on that bank. ``pun_lightning.app.next_view.NextBestView`` wires it to checkpoints, to user
frames and to files.
"""

from __future__ import annotations

import numpy as np
from PIL import Image

from pun_lightning.avs.environment import EnvironmentBase, draw_from_pool
from pun_lightning.avs.methods import get_method
from pun_lightning.avs.rollout import NUM_CANDIDATES, NUM_VIEWS, candidate_set
from pun_lightning.avs.selectors import Selector
from pun_lightning.geometry import DEFAULT_FOV_DEG, DEFAULT_RADIUS_M, intrinsics, look_at, look_at_directions, normalize
from pun_lightning.geometry.frames import roll_correction
from pun_lightning.geometry.samplers import SamplerName, sample_directions
from pun_lightning.views import Views


class CaptureEnvironment(EnvironmentBase):
    """The environment of a capture session: it draws candidates, and never renders.

    Args:
        name: the object's name; it keys the candidate draws (``pun_lightning.seeding``).
        pool: (P, 3) directions to draw candidates from, as a view bank does (None: fresh directions
            from ``sampler``, as a Blender environment does).
    """

    def __init__(self, name: str, pool: np.ndarray | None = None, sampler: SamplerName = "area_uniform"):
        super().__init__(name, DEFAULT_RADIUS_M)
        self.pool = None if pool is None else normalize(np.asarray(pool, np.float64).reshape(-1, 3))
        self.sampler = sampler

    def candidates(self, count: int, rng: np.random.Generator) -> np.ndarray:
        if self.pool is None:
            return sample_directions(self.sampler, count, rng)
        if count > len(self.pool):
            raise ValueError(f"{self.name}: {count} candidates requested but the pool has {len(self.pool)}")
        return draw_from_pool(self.pool, count, rng)  # as BankEnvironment draws

    def observe(self, directions: np.ndarray) -> Views:
        raise RuntimeError(f"{self.name}: a capture session renders nothing; observations come from observe()")

    def max_views(self) -> int:
        return 10**6

    def eval_views(self) -> Views:
        raise RuntimeError(f"{self.name}: a capture session has no evaluation views")

    def mesh(self):
        raise RuntimeError(f"{self.name}: a capture session has no mesh")

    def describe(self) -> dict:
        return {"kind": "capture", "name": self.name, "sampler": self.sampler, "pool": self.pool is not None}


def _as_rgba(image: np.ndarray) -> np.ndarray:
    """(H, W, 3 or 4) uint8 or float → (H, W, 4) float32 straight RGBA in [0, 1] (no alpha: opaque)."""
    image = np.asarray(image)
    if image.ndim != 3 or image.shape[2] not in (3, 4):
        raise ValueError(f"an image must be (H, W, 3) RGB or (H, W, 4) RGBA, got shape {image.shape}")
    values = image.astype(np.float32) / 255.0 if image.dtype == np.uint8 else image.astype(np.float32)
    if not np.isfinite(values).all() or values.min() < 0 or values.max() > 1:
        raise ValueError("an image must hold values in [0, 1] (float) or 0–255 (uint8)")
    if values.shape[2] == 3:
        values = np.concatenate([values, np.ones_like(values[..., :1])], axis=2)
    return values


def capture_views(image: np.ndarray, c2w_model: np.ndarray, intrinsics_px: np.ndarray, size_px: int,
                  fov_deg: float = DEFAULT_FOV_DEG) -> Views:  # fmt: skip
    """One capture as the training camera would have seen it: (H, W, 3|4) image → ``Views`` of one view.

    The output is the ``look_at`` camera at the capture's centre (the training convention: upright,
    looking at the origin) with a ``fov_deg`` field of view over ``size_px`` pixels. Each output pixel
    takes the capture's pixel on the same ray (a homography: the capture's intrinsics, and the small
    rotation between its axes and the look-at ones), sampled bicubically after a box reduction by the
    integer part of the focal-length ratio. Rays outside the capture are background (alpha 0, white
    after compositing). A capture already at the training intrinsics, size and orientation is taken as
    is. The colour is then composited on white and rounded to 8 bits by the same ``upnet_image`` as in
    training (``Views``), and resized to the network's input by its transform.

    Args:
        image: RGB (taken as opaque: a plain white background is what the model has seen) or
            straight-alpha RGBA, uint8 or float in [0, 1].
        c2w_model: (4, 4) the capture's pose in the model's frame.
        intrinsics_px: (3, 3) the capture's pinhole ``K`` in its own pixels.
    """
    rgba = _as_rgba(image)
    target_k = intrinsics(fov_deg, size_px)
    correction = roll_correction(c2w_model)  # look-at axes ← capture axes
    pose = look_at(np.asarray(c2w_model)[:3, 3])
    k = np.asarray(intrinsics_px, np.float64)
    upright = np.allclose(correction, np.eye(3), atol=1e-9)
    if rgba.shape[:2] == (size_px, size_px) and np.allclose(k, target_k) and upright:
        out = rgba
    else:
        factor = max(1, int(min(k[0, 0], k[1, 1]) / target_k[0, 0]))
        source = Image.fromarray(np.rint(rgba * 255).astype(np.uint8), "RGBA")
        if factor > 1:  # a box filter first, so that bicubic sampling does not alias
            source = source.reduce(factor)
            k = np.diag([1.0 / factor, 1.0 / factor, 1.0]) @ k
        # pixel → ray in OpenGL camera axes (x right, y up, −z forward), and back
        to_pixels = lambda kk: np.array([[kk[0, 0], 0, -kk[0, 2]], [0, -kk[1, 1], -kk[1, 2]], [0, 0, -1.0]])  # noqa: E731
        homography = to_pixels(k) @ correction.T @ np.linalg.inv(to_pixels(target_k))
        homography = homography / homography[2, 2]
        # PIL maps output pixel corners to input pixel corners: the same coordinates as K's (centres at +0.5)
        warped = source.transform((size_px, size_px), Image.Transform.PERSPECTIVE, tuple(homography.reshape(-1)[:8]),
                                  Image.Resampling.BICUBIC, fillcolor=(255, 255, 255, 0))  # fmt: skip
        out = np.asarray(warped, np.float32) / 255.0
    depth = np.full((1, size_px, size_px), np.inf, np.float32)  # unknown: no depth reaches selection
    return Views(pose[None], out[None].astype(np.float32), depth, target_k)


class CaptureSession:
    """A selector driven by captures (module docstring).

    Args:
        selector: any ``Selector`` that chooses step by step (``pun`` and its variants, ``random``,
            ``uniform``, ``farthest``).
        env: the session's ``CaptureEnvironment`` (its name and pool fix the candidates).
        seed: the selection seed (as in ``select``).
        num_views: the planned number of views (``uniform`` spreads its plan over them).
        num_candidates: candidates per step.
    """

    def __init__(self, selector: Selector, env: CaptureEnvironment, seed: int = 0, num_views: int = NUM_VIEWS,
                 num_candidates: int = NUM_CANDIDATES):  # fmt: skip
        if num_views < 1 or num_candidates < 1:
            raise ValueError(f"{selector.name}: num_views {num_views} and num_candidates {num_candidates} must be "
                             "at least 1")  # fmt: skip
        self.selector, self.env = selector, env
        self.seed, self.num_views, self.num_candidates = seed, num_views, num_candidates
        self.selector.reset(env, num_views)
        if self.selector.fixed_views(env) is not None:
            raise ValueError(f"{selector.name}: a fixed set of views, not a next-best-view method")
        self.observed: list[Views] = []
        self._chosen: dict[int, np.ndarray] = {}

    def observe(self, views: Views) -> None:
        self.selector.observe(views)
        self.observed.append(views)

    def next_direction(self) -> np.ndarray:
        """(3,) the direction of the next view in the model's frame (the same until the next ``observe``)."""
        if not self.observed:
            raise ValueError(f"{self.env.name}: observe a first capture before asking for the next view")
        step = len(self.observed)
        if step not in self._chosen:
            candidates = candidate_set(self.env, self.seed, step, self.num_candidates)
            self._chosen[step] = np.asarray(self.selector.choose(candidates).direction, np.float64)
        return self._chosen[step]

    def assume(self, direction: np.ndarray) -> None:
        """Take ``direction`` as observed without an image, to plan several views ahead: only for the
        model-free selectors (PUN's next choice needs the image taken there)."""
        if get_method(self.selector.name).needs == "model":
            raise ValueError(f"{self.selector.name}: the next choice needs the image taken at the last one")
        placeholder = Views(look_at_directions(np.asarray(direction)[None]), np.ones((1, 1, 1, 4), np.float32),
                            np.full((1, 1, 1), np.inf, np.float32), intrinsics(DEFAULT_FOV_DEG, 1))  # fmt: skip
        self.observe(placeholder)
