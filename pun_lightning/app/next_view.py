"""Next-best-view for your own camera: ``NextBestView`` (Python) and ``python -m pun_lightning next-view``.

    from pun_lightning import NextBestView
    nbv = NextBestView.from_checkpoint(ckpt, method="pun", centre=(x, y, z), radius=r, seed=0)
    nbv.observe(image, c2w)        # an RGB(A) array or file path, any size; c2w in your frame
    c2w_next = nbv.next_pose()     # (4, 4) camera-to-world in your frame, looking at the centre
    nbv.save("session/"); nbv = NextBestView.load("session/")   # resume a capture session

    python -m pun_lightning next-view --ckpt runs/quickstart/**/last.ckpt --captures DIR --out next.json

Poses use the OpenGL / nerfstudio camera axes (+X right, +Y up, looking along −Z) in your world
frame; ``centre``, ``radius`` and ``up`` (or a full ``rotation``) map that frame onto the model's
(``pun_lightning.geometry.frames``). Images are reframed to the training camera
(``pun_lightning.avs.capture_session.capture_views``). docs/own_captures.md has a worked example.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
import zipfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

from pun_lightning.app.parts import load_model_umaps, resolve_checkpoint
from pun_lightning.avs.capture_session import CaptureEnvironment, CaptureSession, capture_views
from pun_lightning.avs.methods import NEEDS_TEXT, get_method, list_methods, make_selector, method_names
from pun_lightning.avs.rollout import NUM_CANDIDATES, NUM_VIEWS
from pun_lightning.geometry import DEFAULT_FOV_DEG, check_intrinsics, intrinsics, look_at_directions, read_transforms
from pun_lightning.geometry.frames import DISTANCE_TOLERANCE, LOOK_AT_TOLERANCE_DEG, PoseError, WorldFrame
from pun_lightning.views import Views, image_pixels

SESSION_FILE = "session.json"


def _read_image(image: Any, where: str) -> np.ndarray:
    """An array as it is, or a file read by its mode and bit depth (``image_pixels``: a 16-bit grey PNG
    is scaled, not clipped to white), keeping its alpha."""
    if isinstance(image, (str, os.PathLike)):
        try:
            with Image.open(image) as opened:
                opened.load()
                return image_pixels(opened)
        except (OSError, ValueError, Image.DecompressionBombError) as error:  # a header claiming a huge image
            raise ValueError(f"{where}: {image} cannot be read as an image ({error})") from None
    return np.asarray(image)


class NextBestView:
    """A capture session (module docstring). Build it with ``from_checkpoint`` or ``load``."""

    def __init__(self, session: CaptureSession, frame: WorldFrame, settings: dict[str, Any],
                 image_size_px: int, tolerance_deg: float = LOOK_AT_TOLERANCE_DEG):  # fmt: skip
        self.session, self.frame, self.settings = session, frame, settings
        self.image_size_px, self.tolerance_deg = image_size_px, tolerance_deg
        self.poses: list[np.ndarray] = []  # the captures' poses, in the user's frame

    @classmethod
    def from_checkpoint(cls, ckpt: str | None, method: str = "pun", centre=(0.0, 0.0, 0.0), radius: float = 1.0,
                        up=(0.0, 0.0, 1.0), rotation=None, seed: int = 0, num_views: int = NUM_VIEWS,
                        num_candidates: int = NUM_CANDIDATES, name: str = "capture", candidate_pool=None,
                        sampler: str = "area_uniform", policy: dict[str, Any] | None = None,
                        metric: str | None = None, num_anchors: int | None = None,
                        tolerance_deg: float = LOOK_AT_TOLERANCE_DEG) -> NextBestView:  # fmt: skip
        """A new session.

        Args:
            ckpt: a UPNet ``fit`` checkpoint (``pun`` needs one; the others use it only for the image size).
            method: ``pun`` (or a variant, ``pun:small+all@0.1``), ``random``, ``uniform`` or ``farthest``.
            centre, radius: the object's centre and the cameras' distance in your frame.
            up: your frame's up axis (the model's +Z), or ``rotation``: (3, 3) your axes → the model's.
            seed: the selection seed (candidates), as ``select --seed``.
            name: the object's name; with the seed it keys the candidate draws.
            candidate_pool: (P, 3) model-frame directions to draw candidates from (a view bank's); None:
                fresh directions from ``sampler``.
            policy: PUN policy settings over the checkpoint's defaults.
            metric, num_anchors: what your configuration expects of the checkpoint; a checkpoint with
                another metric or anchor count is refused, naming both.
        """
        chosen = get_method(method)
        if not chosen.captures:
            refused = "; ".join(f"{m.name} {'is a fixed set' if m.fixed_set else 'needs ' + NEEDS_TEXT[m.needs]}"
                                for m in list_methods(captures=False))  # fmt: skip
            raise ValueError(f"method {method!r}: next-view chooses with one of {list(method_names(captures=True))} "
                             f"({refused})")  # fmt: skip
        model = None
        image_size = 64
        if ckpt is not None:
            model = load_model_umaps(ckpt)
            for key, expected, actual in (("metric", metric, model.metric),
                                          ("num_anchors", num_anchors, model.num_anchors)):  # fmt: skip
                if expected is not None and expected != actual:
                    raise ValueError(f"{ckpt}: the checkpoint's {key} is {actual!r}, the configuration asks "
                                     f"for {expected!r}")  # fmt: skip
            image_size = int(model.data_hparams.get("image_size") or image_size)
        elif chosen.needs == "model":
            raise ValueError(f"method {method!r} needs a checkpoint (ckpt)")
        frame = (WorldFrame(centre, radius, rotation) if rotation is not None
                 else WorldFrame.from_up(centre, radius, up))  # fmt: skip
        selector = make_selector(method, model, None, policy or {})
        env = CaptureEnvironment(name, candidate_pool, sampler)
        settings = {"ckpt": ckpt, "method": method, "centre": frame.centre.tolist(), "radius": radius,
                    "rotation": frame.rotation.tolist(), "seed": seed, "num_views": num_views,
                    "num_candidates": num_candidates, "name": name, "sampler": sampler, "policy": policy or {},
                    "tolerance_deg": tolerance_deg}  # fmt: skip
        settings["candidate_pool"] = None if candidate_pool is None else np.asarray(candidate_pool).tolist()
        session = CaptureSession(selector, env, seed, num_views, num_candidates)
        return cls(session, frame, settings, image_size, tolerance_deg)

    def observe(self, image: Any, c2w: np.ndarray, intrinsics_px: np.ndarray | None = None,
                fov_deg: float | None = None) -> None:  # fmt: skip
        """Add a capture: an RGB(A) array or image file, and its (4, 4) pose in your frame.

        ``intrinsics_px`` is the capture's pinhole ``K``; else ``fov_deg``, its horizontal field of view
        with a centred principal point; else the training camera's 30°. Nothing changes when the image
        or pose is refused (``ValueError`` / ``PoseError`` naming it)."""
        where = f"capture {len(self.poses)}"
        pixels = _read_image(image, where)
        c2w = np.asarray(c2w, np.float64)
        if c2w.shape != (4, 4):
            raise PoseError(f"{where}: a pose is a 4×4 camera-to-world matrix, got shape {c2w.shape}")
        self.frame.check_poses(c2w[None], self.tolerance_deg, names=[where])
        if pixels.ndim != 3:
            raise ValueError(f"{where}: an image must be (H, W, 3) or (H, W, 4), got shape {pixels.shape}")
        height, width = pixels.shape[:2]
        if intrinsics_px is None:
            k = intrinsics(fov_deg if fov_deg is not None else DEFAULT_FOV_DEG, width, height)
        else:
            k = np.asarray(intrinsics_px, np.float64)
        check_intrinsics(k, width, height, where)
        try:
            views = capture_views(pixels, self.frame.to_model(c2w), k, self.image_size_px)
        except ValueError as error:
            raise ValueError(f"{where}: {error}") from error
        self._add(views, c2w)

    def _add(self, views: Views, c2w_user: np.ndarray) -> None:
        self.session.observe(views)
        self.poses.append(np.asarray(c2w_user, np.float64))

    def next_pose(self) -> np.ndarray:
        """(4, 4) the next camera pose in your frame: at ``radius`` from the centre, looking at it, upright
        about your up axis (the same until the next ``observe``)."""
        direction = self.session.next_direction()
        return self.frame.from_model(look_at_directions(direction, self.frame.model_radius_m))

    def save(self, folder: str | Path) -> Path:
        """Write the session (settings, and every capture as the model saw it) to ``folder``.

        One rename commits it: the captures go to a new ``captures-<n>.npz``, then ``session.json``,
        which names that file, replaces the old one; the older captures file is removed after. An
        interruption anywhere leaves the previous session (or none) loadable."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        observed = Views.concatenate(self.session.observed) if self.session.observed else None
        arrays = {"c2w_user": np.asarray(self.poses).reshape(-1, 4, 4)}
        if observed is not None:
            arrays.update(rgba=observed.rgba, c2w_model=observed.c2w, image=observed.image)
        name = f"captures-{len(self.poses):04d}.npz"
        tmp = folder / (name + ".tmp.npz")
        np.savez_compressed(tmp, **arrays)
        os.replace(tmp, folder / name)
        try:  # the captures file of the session being replaced (none, or an unreadable session file: kept)
            previous = _session_settings(folder).get("captures_file")
        except (FileNotFoundError, ValueError):
            previous = None
        record = {**self.settings, "image_size_px": self.image_size_px, "captures": len(self.poses),
                  "captures_file": name}  # fmt: skip
        (folder / (SESSION_FILE + ".tmp")).write_text(json.dumps(record, indent=2))
        os.replace(folder / (SESSION_FILE + ".tmp"), folder / SESSION_FILE)  # the commit
        if previous not in (None, name):
            (folder / previous).unlink(missing_ok=True)
        # and the captures files of saves interrupted before their commit (no session names them)
        for stale in folder.glob("captures-*.npz"):
            if re.fullmatch(r"captures-\d{4,}\.npz(\.tmp\.npz)?", stale.name) and stale.name != name:
                if _is_captures_file(stale):  # one of ours by its content, not by its name alone
                    stale.unlink(missing_ok=True)
        return folder

    @classmethod
    def load(cls, folder: str | Path) -> NextBestView:
        """The session ``save`` wrote, with its captures observed again (the same next pose). Every setting
        must be there: a hand-edited ``session.json`` without ``seed`` would have loaded with seed 0."""
        folder = Path(folder)
        settings = _session_settings(folder)
        path = folder / SESSION_FILE
        missing = sorted(SESSION_KEYS - set(settings))
        if missing:
            raise ValueError(f"{path}: lacks {missing}; a session file is written by NextBestView.save")
        unknown = sorted(set(settings) - SESSION_KEYS)
        if unknown:
            raise ValueError(f"{path}: unknown key(s) {unknown}; the keys are {sorted(SESSION_KEYS)}")
        pool = settings.pop("candidate_pool")
        count = settings.pop("captures")
        captures = folder / settings.pop("captures_file")
        settings.pop("image_size_px")
        nbv = cls.from_checkpoint(**settings, up=None, candidate_pool=None if pool is None else np.asarray(pool))
        try:
            with np.load(captures, allow_pickle=False) as data:
                arrays = {key: data[key] for key in data.files}
            held = len(arrays["c2w_user"])
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as error:  # a cut file: BadZipFile
            raise ValueError(f"{captures}: not a readable captures file ({error})") from None
        if held != count:
            raise ValueError(f"{path}: lists {count} captures, {captures.name} holds {held}")
        problem = _captures_problem(arrays, count, nbv.image_size_px)
        if problem is not None:
            raise ValueError(f"{captures}: {problem}; a captures file is written by NextBestView.save")
        for index in range(count):
            one = slice(index, index + 1)
            depth = np.full(arrays["rgba"].shape[1:3], np.inf, np.float32)[None]
            k = intrinsics(DEFAULT_FOV_DEG, nbv.image_size_px)
            views = Views(arrays["c2w_model"][one], arrays["rgba"][one], depth, k, arrays["image"][one])
            nbv._add(views, arrays["c2w_user"][index])
        return nbv


def _is_captures_file(path: Path) -> bool:
    """Whether ``path`` is a captures file ``NextBestView.save`` wrote (its arrays, by their names)."""
    try:
        with np.load(path, allow_pickle=False) as data:
            names = set(data.files)
    except (OSError, ValueError, EOFError, zipfile.BadZipFile):
        return False
    return names in ({"c2w_user"}, {"c2w_user", "rgba", "c2w_model", "image"})


def _captures_problem(arrays: dict[str, np.ndarray], count: int, size: int) -> str | None:
    """Why the arrays of a captures file are not ``count`` captures of ``size`` px (None: they are): keys,
    shapes, dtypes and finite poses are checked, not trusted."""
    expected = {"c2w_user": ((count, 4, 4), "f"), "c2w_model": ((count, 4, 4), "f"),
                "rgba": ((count, size, size, 4), "f"), "image": ((count, size, size, 3), "u")}  # fmt: skip
    if count == 0:
        expected = {"c2w_user": expected["c2w_user"]}
    missing = sorted(set(expected) - set(arrays))
    if missing:
        return f"lacks {missing}"
    for key, (shape, kind) in expected.items():
        value = arrays[key]
        if value.shape != shape or value.dtype.kind != kind:
            return f"{key} is {value.dtype} {value.shape}, expected {shape} ({'float' if kind == 'f' else 'uint8'})"
        if kind == "f" and not np.isfinite(value).all():
            return f"{key} holds values that are not finite"
    return None


#: What ``session.json`` holds (``NextBestView.save``): the ``from_checkpoint`` settings and the captures'.
SESSION_KEYS = frozenset({"ckpt", "method", "centre", "radius", "rotation", "seed", "num_views", "num_candidates",
                          "name", "sampler", "policy", "tolerance_deg", "candidate_pool", "image_size_px",
                          "captures", "captures_file"})  # fmt: skip


def _session_settings(folder: Path) -> dict[str, Any]:
    path = folder / SESSION_FILE
    if not path.is_file():
        raise FileNotFoundError(f"{folder}: no {SESSION_FILE} (write one with NextBestView.save)")
    try:
        settings = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise ValueError(f"{path}: not a readable session file ({error})") from None
    if not isinstance(settings, dict):
        raise ValueError(f"{path}: expected a JSON object, got {type(settings).__name__}")
    return settings


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m pun_lightning next-view", description=__doc__.splitlines()[0])
    parser.add_argument("--ckpt", default=None, help="UPNet checkpoint (path or glob; pun needs one)")
    parser.add_argument("--captures", required=True, help="a folder with transforms.json and its images")
    parser.add_argument("--count", type=int, default=1, help="poses to write (more than 1: model-free methods)")
    parser.add_argument("--out", default=None, help="where to write the poses (default: print them)")
    parser.add_argument(
        "--method",
        default="pun",
        help=f"one of {', '.join(method_names(captures=True))} (PUN variants as pun:small+all@0.1)",
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--centre", type=float, nargs=3, default=None, help="object centre (default: the origin)")
    parser.add_argument("--radius", type=float, default=None,
                        help="camera distance (default: the captures' mean distance to the centre)")  # fmt: skip
    parser.add_argument("--up", type=float, nargs=3, default=(0.0, 0.0, 1.0), help="your frame's up axis")
    parser.add_argument("--num-candidates", "--num_candidates", dest="num_candidates", type=int, default=NUM_CANDIDATES)
    parser.add_argument("--name", default=None, help="object name keying the candidate draws (default: the folder's)")
    return parser


def next_view_command(options: argparse.Namespace) -> dict[str, Any]:
    """The next poses for the captures in ``options.captures``; returns the transforms-style JSON."""
    folder = Path(options.captures)
    if not folder.is_dir():
        raise ValueError(f"--captures {folder} is not a folder (it is the folder that holds transforms.json and its "
                         "images)" if folder.exists() else f"--captures {folder} does not exist")  # fmt: skip
    transforms = folder / "transforms.json"
    cameras = read_transforms(transforms)
    for index, path in enumerate(cameras.file_paths):  # the images are the folder's own
        if Path(path).is_absolute() or not (folder / path).resolve().is_relative_to(folder.resolve()):
            raise ValueError(f"{transforms}: frame {index}: file_path {path!r} is outside {folder}; captures "
                             "are read from their own folder")  # fmt: skip
    centre = np.asarray(options.centre if options.centre is not None else (0.0, 0.0, 0.0), np.float64)
    if options.radius is not None and not options.radius > 0:
        raise ValueError(f"--radius {options.radius}: the cameras' distance from the centre is positive")
    distances = np.linalg.norm(cameras.positions - centre, axis=1)
    if len(distances) > 1 and distances.min() > 0 and distances.max() / distances.min() > 1 + DISTANCE_TOLERANCE:
        near, far = int(distances.argmin()), int(distances.argmax())  # each was within 25 % of their own mean
        raise ValueError(f"{transforms}: frame {far} is {distances[far]:.4g} from the centre and frame {near} "
                         f"{distances[near]:.4g}, {distances[far] / distances[near]:.2f}x as far (at most "
                         f"{1 + DISTANCE_TOLERANCE:.2f}x: the model saw every view from one distance); leave out "
                         "the captures at another distance")  # fmt: skip
    radius = options.radius if options.radius is not None else float(distances.mean())
    ckpt = resolve_checkpoint(options.ckpt) if options.ckpt is not None else None
    count = options.count
    if count < 1:
        raise ValueError(f"--count {count}: ask for at least one pose")
    if options.num_candidates < 1:
        raise ValueError(f"--num-candidates {options.num_candidates}: at least one candidate a step")
    if count > 1 and get_method(options.method).needs == "model":
        raise ValueError("--count > 1 with pun: PUN's next choice depends on the image taken at the one before, "
                         "so it chooses one pose per capture; run next-view after each capture")  # fmt: skip
    nbv = NextBestView.from_checkpoint(ckpt, options.method, centre, radius, up=options.up, seed=options.seed,
                                       num_candidates=options.num_candidates,
                                       name=options.name or folder.resolve().name)  # fmt: skip
    missing = [path for path in cameras.file_paths if not (folder / path).is_file()]
    if missing:
        raise FileNotFoundError(f"{folder / 'transforms.json'}: {len(missing)} of {len(cameras)} images are "
                                f"missing, first {folder / missing[0]}")  # fmt: skip
    for index, path in enumerate(cameras.file_paths):
        where = f"{transforms}: frame {index} ({path})"
        pixels = _read_image(folder / path, where)  # read once: its size is checked, then it is observed
        height, width = pixels.shape[:2]
        if (width, height) != (cameras.width_px, cameras.height_px):
            raise ValueError(f"{where} is {width}×{height} px, the file declares "
                             f"w × h = {cameras.width_px}×{cameras.height_px}")  # fmt: skip
        try:
            nbv.observe(pixels, cameras.c2w[index], cameras.intrinsics)
        except ValueError as error:
            raise ValueError(f"{where}: {error}") from error
    poses = []
    for _ in range(count):
        pose = nbv.next_pose()
        poses.append(pose)
        if len(poses) < count:
            nbv.session.assume(nbv.session.next_direction())
    return {"camera_angle_x": float(np.radians(DEFAULT_FOV_DEG)), "centre": centre.tolist(), "radius": radius,
            "method": options.method, "seed": options.seed, "captures": len(cameras),
            "frames": [{"file_path": f"next_{i:02d}.png", "transform_matrix": pose.tolist()}
                       for i, pose in enumerate(poses)]}  # fmt: skip


#: The keys of the poses file ``--out`` writes: an existing file is replaced only when it is one.
POSES_KEYS = frozenset({"method", "seed", "captures", "frames"})


def _is_poses_file(path: Path) -> bool:
    """Whether ``path`` is a poses file an earlier ``next-view --out`` wrote."""
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return False
    return isinstance(data, dict) and POSES_KEYS <= set(data)


def main(args: Sequence[str] | None = None) -> int:
    options = _parser().parse_args(list(args) if args is not None else None)
    out = None if options.out is None else Path(options.out)
    if out is not None and (out.is_dir() or not out.parent.is_dir()):
        problem = "is a folder" if out.is_dir() else f"is in a folder that does not exist ({out.parent})"
        raise SystemExit(f"next-view: --out {out} {problem}; name a file in an existing folder")
    if out is not None and out.exists() and not _is_poses_file(out):  # a user's file (the captures' transforms)
        raise SystemExit(f"next-view: --out {out}: a file that next-view did not write (not its poses: "
                         f"{sorted(POSES_KEYS)}); nothing was written: name a new file or an earlier "
                         "--out")  # fmt: skip
    try:
        result = next_view_command(options)
    except (ValueError, FileNotFoundError, KeyError) as error:
        raise SystemExit(f"next-view: {error}") from error
    text = json.dumps(result, indent=2)
    if out is None:
        print(text)
        return 0
    temporary = out.with_name(f".{out.name}.{os.getpid()}.tmp")  # the poses a previous run wrote stay whole
    try:
        temporary.write_text(text + "\n")
        os.replace(temporary, out)
    finally:
        temporary.unlink(missing_ok=True)
    print(f"next-view: {len(result['frames'])} pose(s) written to {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
