"""``next-view`` and ``NextBestView`` refuse impossible cameras, images and sessions, in one line each.

Model-free methods (``random``, ``uniform``) need no checkpoint, so every case runs on plain files
written here; the checks are the same for ``pun``.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from pun_lightning.app.next_view import SESSION_FILE, NextBestView, _read_image
from pun_lightning.app.next_view import main as next_view
from pun_lightning.geometry import fibonacci_sphere, look_at_directions
from pun_lightning.training.datamodule import read_image

RADIUS = 2.0


def _captures(folder: Path, count: int = 2, size=(32, 32), declared=None, distances=None, **camera) -> Path:
    """``count`` RGB captures looking at the origin from ``RADIUS`` (or ``distances``), and their
    ``transforms.json`` (``camera`` overrides its top-level keys; ``declared`` its w × h)."""
    folder.mkdir(parents=True, exist_ok=True)
    poses = look_at_directions(fibonacci_sphere(count), RADIUS)
    if distances is not None:
        poses[:, :3, 3] *= np.asarray(distances)[:, None] / RADIUS
    frames = []
    for index, pose in enumerate(poses):
        pixels = np.full((size[1], size[0], 3), 255, np.uint8)
        pixels[size[1] // 4 : size[1] // 2, size[0] // 4 : size[0] // 2] = (40 * index, 90, 160)
        Image.fromarray(pixels).save(folder / f"{index}.png")
        frames.append({"file_path": f"{index}.png", "transform_matrix": pose.tolist()})
    width, height = declared or size
    data = {"camera_angle_x": np.radians(30.0), "w": width, "h": height, "frames": frames, **camera}
    (folder / "transforms.json").write_text(json.dumps(data))
    return folder


def _refused(args: list[str], *fragments: str) -> str:
    with pytest.raises(SystemExit) as refused:
        next_view(["--method", "random", *args])
    message = str(refused.value.code)
    assert message.startswith("next-view: ") and "\n" not in message, message
    for fragment in fragments:
        assert fragment in message, (fragment, message)
    return message


@pytest.mark.parametrize(("camera", "fragment"), [
    ({"fl_x": 0.0}, "fl_x = 0 px; a focal length is positive"),
    ({"fl_x": -40.0}, "fl_x = -40 px; a focal length is positive"),  # it turned the image 180°
    ({"w": 0}, "'w' = 0; expected a positive whole number of pixels"),
    ({"cx": 500.0}, "cx = 500 px is outside the image (0..32 px)"),
])  # fmt: skip
def test_an_impossible_camera_is_refused(camera, fragment, tmp_path):
    folder = _captures(tmp_path / "captures", **camera)
    _refused(["--captures", str(folder)], "transforms.json", fragment)


def test_an_image_of_another_size_than_declared_is_refused(tmp_path):
    folder = _captures(tmp_path / "captures", size=(64, 48), declared=(32, 32))
    _refused(["--captures", str(folder)], "frame 0 (0.png) is 64×48 px, the file declares w × h = 32×32")


def test_a_16_bit_grey_capture_is_read_as_predict_reads_it(tmp_path):
    ramp = (np.linspace(0, 65535, 32 * 32).reshape(32, 32)).astype(np.uint16)
    path = tmp_path / "grey16.png"
    Image.fromarray(ramp).save(path)
    assert Image.open(path).mode.startswith("I;16")
    ours = _read_image(path, "capture 0")
    np.testing.assert_array_equal(ours, read_image(path))
    assert (ours == 255).mean() < 0.01  # it was 66 % white: PIL's conversion clips 16-bit values


@pytest.mark.parametrize(("distances", "radius", "fragment"), [
    ((RADIUS * 0.02,), ["--radius", str(RADIUS)], "2% of the radius 2"),  # inside the object
    ((RADIUS * 100,), ["--radius", str(RADIUS)], "10000% of the radius 2"),
])  # fmt: skip
def test_a_camera_far_from_the_radius_is_refused(distances, radius, fragment, tmp_path):
    folder = _captures(tmp_path / "captures", count=len(distances), distances=distances)
    _refused(["--captures", str(folder), *radius], "the camera is", fragment, "tolerance ±25%")


@pytest.mark.parametrize(("distances", "radius", "fragment"), [
    ((RADIUS * 0.02, RADIUS), ["--radius", str(RADIUS)], "50.00x as far"),
    ((RADIUS, RADIUS, RADIUS * 100), [], "100.00x as far"),
    ((RADIUS, RADIUS * 1.6), [], "frame 1 is 3.2 from the centre and frame 0 2, 1.60x as far"),  # both within 25 %
    ((RADIUS, RADIUS * 1.6), ["--radius", str(RADIUS * 1.3)], "1.60x as far"),  # of their mean: they passed
])  # fmt: skip
def test_captures_at_different_distances_are_refused(distances, radius, fragment, tmp_path):
    folder = _captures(tmp_path / "captures", count=len(distances), distances=distances)
    _refused(["--captures", str(folder), *radius], "transforms.json", fragment, "at most 1.25x")


def test_radius_zero_count_beyond_the_plan_and_no_candidates_are_refused(tmp_path):
    folder = _captures(tmp_path / "captures")
    _refused(["--captures", str(folder), "--radius", "0"], "--radius 0.0: the cameras' distance")
    _refused(["--captures", str(folder), "--num-candidates", "0"], "--num-candidates 0")
    with pytest.raises(SystemExit) as refused:  # uniform plans 20 views: two captures and 19 more is one too many
        next_view(["--method", "uniform", "--captures", str(folder), "--count", "19"])
    assert "uniform: its plan has num_views = 20 views and all are chosen" in str(refused.value.code)
    assert next_view(["--method", "uniform", "--captures", str(folder), "--count", "18",
                      "--out", str(tmp_path / "next.json")]) == 0  # fmt: skip
    assert len(json.loads((tmp_path / "next.json").read_text())["frames"]) == 18


@pytest.mark.parametrize("path", ["../outside.png", "/etc/hostname"])
def test_images_outside_the_captures_folder_are_refused(path, tmp_path):
    folder = _captures(tmp_path / "captures")
    Image.fromarray(np.full((32, 32, 3), 255, np.uint8)).save(tmp_path / "outside.png")
    data = json.loads((folder / "transforms.json").read_text())
    data["frames"][1]["file_path"] = path
    (folder / "transforms.json").write_text(json.dumps(data))
    _refused(["--captures", str(folder)], f"frame 1: file_path {path!r} is outside")


def _session(tmp_path: Path) -> tuple[NextBestView, Path]:
    folder = _captures(tmp_path / "captures", count=3)
    nbv = NextBestView.from_checkpoint(None, "random", radius=RADIUS, seed=5, name="mug/cap")
    poses = look_at_directions(fibonacci_sphere(3), RADIUS)
    for index in range(2):
        nbv.observe(folder / f"{index}.png", poses[index])
    return nbv, poses[2]


def test_a_save_interrupted_before_its_commit_leaves_the_previous_session_loadable(tmp_path, monkeypatch):
    nbv, third = _session(tmp_path)
    session = tmp_path / "session"
    nbv.save(session)
    expected = nbv.next_pose()
    nbv.observe(_captures(tmp_path / "more", count=3) / "2.png", third)
    import pun_lightning.app.next_view as module

    real_replace = module.os.replace

    def dies_at_the_commit(source, target):
        if Path(target).name == SESSION_FILE:
            raise OSError("killed")
        real_replace(source, target)

    monkeypatch.setattr(module.os, "replace", dies_at_the_commit)
    with pytest.raises(OSError, match="killed"):
        nbv.save(session)
    monkeypatch.undo()
    assert sorted(path.name for path in session.glob("captures-*.npz")) == ["captures-0002.npz", "captures-0003.npz"]
    again = NextBestView.load(session)  # the session of two captures, as saved the first time
    assert len(again.poses) == 2
    np.testing.assert_allclose(again.next_pose(), expected)
    again.save(session)  # the interrupted save's captures file, which no session names, is not left behind
    assert sorted(path.name for path in session.glob("captures-*.npz")) == ["captures-0002.npz"]
    nbv.save(session)  # saved whole: three captures, and only the newest captures file is kept
    assert len(NextBestView.load(session).poses) == 3
    assert sorted(path.name for path in session.glob("captures-*.npz")) == ["captures-0003.npz"]


def test_a_session_file_without_a_setting_or_unreadable_is_refused_by_name(tmp_path):
    nbv, _ = _session(tmp_path)
    session = nbv.save(tmp_path / "session")
    path = session / SESSION_FILE
    settings = json.loads(path.read_text())
    path.write_text(json.dumps({key: value for key, value in settings.items() if key != "seed"}))
    with pytest.raises(ValueError, match=rf"{path}: lacks \['seed'\]"):  # it loaded with seed 0
        NextBestView.load(session)
    path.write_text("{not json")
    with pytest.raises(ValueError, match=rf"{path}: not a readable session file"):
        NextBestView.load(session)


def test_out_replaces_the_poses_whole_and_a_bad_out_is_one_line(tmp_path, monkeypatch):
    """``--out`` wrote in place: on a full disk the previous poses were left cut while the message said
    the finished work was kept; an ``--out`` in a missing folder was a traceback."""
    import errno
    import pathlib

    folder = _captures(tmp_path / "captures")
    out = tmp_path / "next.json"
    base = ["--method", "uniform", "--captures", str(folder), "--out", str(out)]
    assert next_view(base) == 0
    before = out.read_text()
    real = pathlib.Path.write_text

    def full_disk(self, *args, **kwargs):
        real(self, "{cut", encoding="utf-8")  # a write that fails part-way
        raise OSError(errno.ENOSPC, "No space left on device", str(self))

    monkeypatch.setattr(pathlib.Path, "write_text", full_disk)
    with pytest.raises(OSError):
        next_view([*base, "--count", "2"])
    monkeypatch.undo()
    assert out.read_text() == before  # the previous poses, whole
    assert sorted(path.name for path in tmp_path.iterdir()) == ["captures", "next.json"]  # no temporary left
    _refused(["--captures", str(folder), "--out", str(tmp_path / "missing" / "next.json")],
             "is in a folder that does not exist")  # fmt: skip
    _refused(["--captures", str(folder), "--out", str(folder)], "is a folder")


def _edited(tmp_path, edit) -> Path:
    folder = _captures(tmp_path / "captures")
    data = json.loads((folder / "transforms.json").read_text())
    edit(data)
    (folder / "transforms.json").write_text(json.dumps(data))
    return folder


def _focal(value):
    def edit(data):
        data.pop("camera_angle_x", None)
        data.update(fl_x=value, fl_y=value, cx=16, cy=16)

    return edit


@pytest.mark.parametrize(
    "edit, fragment",
    [
        (lambda d: d.update(camera_angle_x=0), "'camera_angle_x' = 0.0 rad; a field of view is between 0 and π"),
        (lambda d: d.update(camera_angle_x=3.13), "gives a 179° field of view over 32 px"),
        (_focal(1e12), "fl_x = 1e+12 px gives a 1.83e-09° field of view"),
        (_focal(1e-9), "fl_x = 1e-09 px gives a 180° field of view"),
        (lambda d: d.update(w=32.9), "'w' = 32.9; expected a positive whole number of pixels"),
        (lambda d: d.update(frames=None), "'frames' must be a list of frames, got NoneType"),
        (lambda d: d["frames"][0].update(transform_matrix=[[1, 0], [0]]), "frame 0 'transform_matrix' must be a 4×4"),
        (lambda d: d["frames"][0].update(transform_matrix="eye"), "frame 0 'transform_matrix' must be a 4×4"),
    ],
    ids=["angle-0", "angle-179", "fl-1e12", "fl-1e-9", "w-32.9", "frames-null", "ragged", "string"],
)
def test_a_degenerate_camera_or_a_malformed_file_is_one_line_naming_the_file(edit, fragment, tmp_path):
    """Tracebacks (a division by zero, an integer overflow, None not iterable) or values passed in silence
    (a 179° pinhole, w truncated to 32)."""
    folder = _edited(tmp_path, edit)
    _refused(["--captures", str(folder)], f"{folder / 'transforms.json'}: ", fragment)


def test_captures_naming_a_file_is_one_line(tmp_path):
    folder = _captures(tmp_path / "captures")
    _refused(["--captures", str(folder / "transforms.json")], "is not a folder")


def test_a_cut_or_edited_captures_file_is_refused_by_name(tmp_path):
    """A captures file cut short was a BadZipFile traceback; one of the wrong shape or dtype reached the model."""
    nbv, _ = _session(tmp_path)
    session = nbv.save(tmp_path / "session")
    captures = session / "captures-0002.npz"
    whole = captures.read_bytes()
    captures.write_bytes(whole[: len(whole) // 2])
    with pytest.raises(ValueError, match=rf"{captures}: not a readable captures file"):
        NextBestView.load(session)
    with np.load(io.BytesIO(whole)) as data:
        arrays = {key: data[key] for key in data.files}
    edits = (
        ("image", arrays["image"].astype(np.float32), r"image is float32 .*expected .*uint8"),
        ("c2w_model", np.full_like(arrays["c2w_model"], np.nan), "c2w_model holds values that are not finite"),
        ("rgba", arrays["rgba"][:, :8], r"rgba is float32 \(2, 8,"),
    )
    for key, value, message in edits:
        np.savez(captures, **{**arrays, key: value})
        with pytest.raises(ValueError, match=rf"{captures}: {message}"):
            NextBestView.load(session)


def test_an_image_whose_header_claims_a_huge_size_is_named_not_a_traceback(tmp_path):
    """PIL's DecompressionBombError is no OSError: ``next-view`` and ``predict`` stopped with its traceback."""
    import struct
    import zlib

    from pun_lightning.formats.shards import DatasetError

    folder = _captures(tmp_path / "captures")
    bomb = folder / "0.png"
    data = bytearray(bomb.read_bytes())  # IHDR: width and height at bytes 16-24, its CRC after them
    data[16:24] = struct.pack(">II", 200_000, 200_000)
    data[29:33] = struct.pack(">I", zlib.crc32(bytes(data[12:29])))
    bomb.write_bytes(bytes(data))
    _refused(["--captures", str(folder)], "0.png cannot be read as an image", "decompression bomb")
    with pytest.raises(DatasetError, match=r"0\.png: not a readable image .*decompression bomb"):
        read_image(bomb)
