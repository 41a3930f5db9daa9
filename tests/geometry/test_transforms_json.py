"""transforms.json camera sets: the shipped evaluation poses, round trips and clear errors."""

import json

import numpy as np
import pytest

from pun_lightning.geometry import (
    DEFAULT_RADIUS_M,
    CameraSet,
    fibonacci_sphere,
    load_eval_poses,
    look_at_directions,
    read_transforms,
    write_transforms,
)


def test_eval_poses_radius_and_fov():
    cameras = load_eval_poses()
    assert len(cameras) == 40
    np.testing.assert_allclose(np.linalg.norm(cameras.positions, axis=1), DEFAULT_RADIUS_M, atol=1e-4)
    assert cameras.fov_x_deg == pytest.approx(30.0, abs=1e-9)
    assert cameras.fov_y_deg == pytest.approx(30.0, abs=1e-9)
    assert (cameras.width_px, cameras.height_px) == (512, 512)
    assert len(np.unique(np.round(cameras.positions, 3), axis=0)) == 32  # each pole five times


def test_round_trip(tmp_path):
    poses = look_at_directions(fibonacci_sphere(7))
    cameras = CameraSet.from_fov(poses, fov_deg=30.0, size_px=64)
    path = write_transforms(tmp_path / "scene" / "transforms.json", cameras, extra={"aabb_scale": 1})
    again = read_transforms(path)
    np.testing.assert_allclose(again.c2w, poses)
    assert again.file_paths == cameras.file_paths
    assert (again.width_px, again.fl_x, again.cx) == (64, cameras.fl_x, 32.0)
    assert json.loads(path.read_text())["aabb_scale"] == 1


def test_camera_angle_x_only_file(tmp_path):
    path = tmp_path / "transforms.json"
    frame = {"file_path": "a.png", "transform_matrix": np.eye(4).tolist()}
    path.write_text(json.dumps({"camera_angle_x": np.radians(30.0), "w": 512, "h": 512, "frames": [frame]}))
    assert read_transforms(path).fl_x == pytest.approx(955.405, abs=1e-3)


@pytest.mark.parametrize(
    ("remove", "message"),
    [
        (("frames", 3, "transform_matrix"), "frame 3 has no field 'transform_matrix'"),
        (("frames", 0, "file_path"), "frame 0 has no field 'file_path'"),
        (("w",), "the top level has no field 'w'"),
        (("frames",), "the top level has no field 'frames'"),
    ],
)
def test_missing_field_is_named(tmp_path, remove, message):
    cameras = CameraSet.from_fov(look_at_directions(fibonacci_sphere(5)), fov_deg=30.0, size_px=64)
    path = write_transforms(tmp_path / "transforms.json", cameras)
    data = json.loads(path.read_text())
    holder = data
    for key in remove[:-1]:
        holder = holder[key]
    del holder[remove[-1]]
    path.write_text(json.dumps(data))
    with pytest.raises(KeyError, match=message) as error:
        read_transforms(path)
    assert str(path) in str(error.value)


def test_missing_focal_length_and_bad_matrix(tmp_path):
    path = tmp_path / "transforms.json"
    path.write_text(json.dumps({"w": 8, "h": 8, "frames": []}))
    with pytest.raises(KeyError, match="neither 'fl_x' nor 'camera_angle_x'"):
        read_transforms(path)
    path.write_text(
        json.dumps({"w": 8, "h": 8, "fl_x": 4, "frames": [{"file_path": "a", "transform_matrix": [[1, 0]]}]})
    )
    with pytest.raises(ValueError, match="frame 0 'transform_matrix' must be a 4×4 matrix"):
        read_transforms(path)
    path.write_text("{not json")
    with pytest.raises(ValueError, match="not valid JSON"):
        read_transforms(path)
