"""Look-at poses, intrinsics and projection, against hand-worked answers and the reference poses."""

import numpy as np
import pytest
import torch

from pun_lightning.geometry import (
    DEFAULT_FOV_DEG,
    DEFAULT_RADIUS_M,
    focal_length_px,
    intrinsics,
    load_eval_poses,
    look_at,
    look_at_directions,
    pixel_centres,
    project,
    project_torch,
    sample_area_uniform,
    unproject,
    unproject_torch,
    world_to_camera,
)


def test_defaults_match_the_protocol():
    assert DEFAULT_RADIUS_M == 2.732
    assert DEFAULT_FOV_DEG == 30.0
    # fx = 0.5 · 512 / tan(15°) = 955.405 px (PROTOCOL §1).
    assert focal_length_px(30.0, 512) == pytest.approx(955.405, abs=1e-3)
    np.testing.assert_allclose(intrinsics(30.0, 64), [[119.4256, 0, 32], [0, 119.4256, 32], [0, 0, 1]], atol=1e-4)


def test_look_at_camera_on_the_x_axis_by_hand():
    # Camera at +X looking at the origin: it looks along −X, image up is world +Z, image right is +Y.
    pose = look_at(np.array([2.0, 0.0, 0.0]))
    expected = np.array([[0.0, 0.0, 1.0, 2.0], [1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
    np.testing.assert_allclose(pose, expected, atol=1e-15)


def test_look_at_points_minus_z_at_the_origin_with_up_towards_world_z():
    positions = np.concatenate([sample_area_uniform(500, seed=0), [[0, 0, 1.0], [0, 0, -1.0]]]) * DEFAULT_RADIUS_M
    poses = look_at(positions)
    forward = -poses[:, :3, 2]
    np.testing.assert_allclose(forward, -positions / np.linalg.norm(positions, axis=1, keepdims=True), atol=1e-12)
    assert np.all(poses[:, 2, 1] >= -1e-12)  # camera +Y has a non-negative world-Z component
    rotations = poses[:, :3, :3]
    np.testing.assert_allclose(
        rotations @ np.swapaxes(rotations, 1, 2), np.broadcast_to(np.eye(3), rotations.shape), atol=1e-12
    )
    np.testing.assert_allclose(np.linalg.det(rotations), 1.0, atol=1e-12)
    # Image right is horizontal away from the poles (no roll).
    np.testing.assert_allclose(poses[:-2, 2, 0], 0.0, atol=1e-12)


def test_pole_fallback_is_the_documented_limit():
    north, south = look_at(np.array([[0, 0, 3.0], [0, 0, -3.0]]))
    np.testing.assert_allclose(north[:3, :3], [[-1, 0, 0], [0, -1, 0], [0, 0, 1]], atol=1e-15)
    np.testing.assert_allclose(south[:3, :3], [[-1, 0, 0], [0, 1, 0], [0, 0, -1]], atol=1e-15)
    # It is the limit of regular poses approaching along φ = 90°.
    near_north = look_at(np.array([0.0, 1e-6, 3.0]))
    np.testing.assert_allclose(near_north[:3, :3], north[:3, :3], atol=1e-6)


def test_look_at_reproduces_the_reference_evaluation_poses():
    cameras = load_eval_poses()
    ours = look_at(cameras.positions)
    north = np.isclose(cameras.positions[:, 2], DEFAULT_RADIUS_M, atol=1e-4)
    # Everywhere but the north pole the reference is exactly a Z-up look-at camera.
    np.testing.assert_allclose(ours[~north], cameras.c2w[~north], atol=1e-6)
    # At the north pole the reference itself uses two rolls (3 poses one way, 2 the other, 180° apart);
    # ours matches the majority, and always looks straight down.
    matches = np.all(np.isclose(ours[north], cameras.c2w[north], atol=1e-6), axis=(1, 2))
    assert matches.sum() == 3
    np.testing.assert_allclose(ours[north][:, :3, 2], cameras.c2w[north][:, :3, 2], atol=1e-6)


def test_look_at_directions_scales_to_the_radius():
    poses = look_at_directions(np.array([[0.0, 3.0, 4.0]]), radius_m=2.0)
    np.testing.assert_allclose(poses[0, :3, 3], [0.0, 1.2, 1.6])


def test_project_by_hand():
    pose = look_at(np.array([2.0, 0.0, 0.0]))  # right = +Y, up = +Z, depth along −X
    k = intrinsics(30.0, 64)
    focal = k[0, 0]
    points = np.array([[0.0, 0.0, 0.0], [0.0, 0.1, 0.0], [0.0, 0.0, 0.1], [0.5, 0.0, 0.0]])
    uv, depth = project(points, pose, k)
    np.testing.assert_allclose(depth, [2.0, 2.0, 2.0, 1.5])
    np.testing.assert_allclose(uv[0], [32.0, 32.0])
    np.testing.assert_allclose(uv[1], [32.0 + focal * 0.1 / 2.0, 32.0])  # world +Y is image right
    np.testing.assert_allclose(uv[2], [32.0, 32.0 - focal * 0.1 / 2.0])  # world +Z is image up (v down)


def test_project_unproject_round_trip_and_inverse_pose():
    poses = look_at(sample_area_uniform(4, seed=5) * DEFAULT_RADIUS_M)
    k = intrinsics(30.0, 128)
    points = np.random.default_rng(0).uniform(-0.5, 0.5, size=(4, 100, 3))
    uv, depth = project(points, poses, k)
    np.testing.assert_allclose(unproject(uv, depth, poses, k), points, atol=1e-12)
    np.testing.assert_allclose(world_to_camera(poses) @ poses, np.broadcast_to(np.eye(4), poses.shape), atol=1e-12)


def test_pixel_centres_numpy_and_torch():
    np.testing.assert_array_equal(pixel_centres(np.array([0, 2]), np.array([1, 3])), [[1.5, 0.5], [3.5, 2.5]])
    assert pixel_centres(torch.tensor([0, 2]), torch.tensor([1, 3])).tolist() == [[1.5, 0.5], [3.5, 2.5]]


def test_torch_projection_matches_numpy():
    poses = look_at(sample_area_uniform(3, seed=2) * DEFAULT_RADIUS_M)
    k = intrinsics(30.0, 64)
    points = np.random.default_rng(1).uniform(-0.5, 0.5, size=(50, 3))
    uv, depth = project_torch(torch.as_tensor(points), torch.as_tensor(poses), torch.as_tensor(k))
    expected_uv, expected_depth = project(np.broadcast_to(points, (3, 50, 3)), poses, k)
    np.testing.assert_allclose(uv.numpy(), expected_uv, atol=1e-9)
    np.testing.assert_allclose(depth.numpy(), expected_depth, atol=1e-12)
    pose_of_pixel = torch.as_tensor(poses[[0, 1, 2, 0]])
    world = unproject_torch(uv[[0, 1, 2, 0], [0, 1, 2, 3]], depth[[0, 1, 2, 0], [0, 1, 2, 3]], pose_of_pixel,
                            torch.as_tensor(k))  # fmt: skip
    np.testing.assert_allclose(world.numpy(), points[:4], atol=1e-12)
    camera = torch.as_tensor(look_at(np.array([[2.0, 0.0, 0.0]])))  # looks down −X
    uv, depth = project_torch(torch.tensor([[3.0, 0.0, 0.0], [1.0, 0.0, 0.0]], dtype=torch.float64), camera,
                              torch.as_tensor(k))  # fmt: skip
    assert depth[0].tolist() == [-1.0, 1.0] and torch.isfinite(uv).all()  # behind: negative depth, finite pixels


def test_bad_camera_input_is_rejected():
    with pytest.raises(ValueError, match="zero length"):
        look_at(np.zeros(3))
    with pytest.raises(ValueError, match="fov_deg must be in"):
        intrinsics(0.0, 64)
    with pytest.raises(ValueError, match="positive number of pixels"):
        intrinsics(30.0, 0)
