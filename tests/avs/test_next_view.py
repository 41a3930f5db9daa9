"""Next-best-view for captured images: the ``NextBestView`` API and ``next-view``, driven by a view bank."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from PIL import Image

from pun_lightning.avs.capture_session import capture_views
from pun_lightning.avs.environment import BankEnvironment
from pun_lightning.avs.methods import make_selector
from pun_lightning.avs.rollout import rollout
from pun_lightning.formats.banks import find_banks
from pun_lightning.geometry import intrinsics, look_at_directions, minimal_rotation, normalize
from pun_lightning.geometry.frames import PoseError, WorldFrame

pytestmark = pytest.mark.blender  # the view banks are rendered with bpy


@pytest.fixture(scope="module")
def checkpoint(tiny_dataset, tmp_path_factory):
    """A tiny UPNet fitted one epoch on the numpy-written shards."""
    from pun_lightning.app.train import main

    root = tmp_path_factory.mktemp("nbv-fit")
    callbacks = [{"class_path": "lightning.pytorch.callbacks.ModelCheckpoint", "init_args": {"save_last": True}}]
    main(["fit", "--config", "tests/conf/tiny_upnet.yaml", "--data.root", str(tiny_dataset),
          f"--trainer.default_root_dir={root}", "--trainer.enable_checkpointing=true",
          f"--trainer.callbacks={json.dumps(callbacks)}"])  # fmt: skip
    return str(root / "checkpoints" / "last.ckpt")


def _user_frame() -> WorldFrame:
    """A world frame moved, scaled and rotated away from the model's."""
    axis = normalize(np.array([0.3, -0.5, 0.8]))
    turn = minimal_rotation(np.array([0.0, 0.0, 1.0]), axis) @ minimal_rotation(np.array([1.0, 0, 0]), [0, 1.0, 0])
    return WorldFrame(centre=np.array([1.5, -0.25, 4.0]), radius_m=0.41, rotation=turn)


@pytest.mark.slow  # trains a tiny UPNet first
def test_the_api_chooses_the_views_select_chooses_in_a_moved_scaled_rotated_frame(checkpoint, tiny_banks, tmp_path):
    from pun_lightning import NextBestView
    from pun_lightning.app.parts import load_model_umaps

    env = BankEnvironment(find_banks(tiny_banks)[0])
    selector = make_selector("pun", load_model_umaps(checkpoint))
    _, views = rollout(env, selector, num_views=5, seed=3, num_candidates=32)
    frame = _user_frame()
    nbv = NextBestView.from_checkpoint(checkpoint, "pun", centre=frame.centre, radius=frame.radius_m,
                                       rotation=frame.rotation, seed=3, num_views=5, num_candidates=32,
                                       name=env.name, candidate_pool=env.bank.views.directions)  # fmt: skip
    user_poses = frame.from_model(views.c2w)
    nbv.observe(views.image[0], user_poses[0])  # UPNet's image of the bank view, as a camera would give it
    for step in range(1, 5):
        chosen = nbv.next_pose()
        np.testing.assert_allclose(chosen, user_poses[step], atol=1e-9)  # select's view, mapped back
        if step == 2:  # a saved and reloaded session chooses the same
            reloaded = NextBestView.load(nbv.save(tmp_path / "session"))
            np.testing.assert_allclose(reloaded.next_pose(), chosen, atol=1e-12)
        nbv.observe(views.image[step], chosen)
    assert len(nbv.poses) == 5


@pytest.mark.slow  # trains a tiny UPNet first
def test_bad_captures_are_refused_by_name_and_leave_the_session_unchanged(checkpoint, tiny_banks, tmp_path):
    from pun_lightning import NextBestView

    bank = find_banks(tiny_banks)[0]
    views = BankEnvironment(bank).bank.views
    frame = _user_frame()
    nbv = NextBestView.from_checkpoint(checkpoint, "pun", centre=frame.centre, radius=frame.radius_m,
                                       rotation=frame.rotation, num_candidates=32)  # fmt: skip
    pose = frame.from_model(views.c2w[0])
    nbv.observe(views.image[0], pose)
    before = nbv.next_pose()
    askew = pose.copy()
    askew[:3, :3] = pose[:3, :3] @ minimal_rotation(np.array([0.0, 0, -1]), normalize(np.array([0.3, 0, -1])))
    nan = pose.copy()
    nan[0, 3] = np.nan
    sheared = pose.copy()
    sheared[:3, 0] *= 1.5
    (tmp_path / "broken.png").write_text("not an image")
    cases = [
        (views.image[1], askew, PoseError, r"capture 1: the camera looks 16\.7° away from the centre"),
        (views.image[1], nan, PoseError, "capture 1: the pose has non-finite values"),
        (views.image[1], sheared, PoseError, "capture 1: not a rigid camera-to-world transform"),
        (tmp_path / "broken.png", pose, ValueError, r"capture 1: .*broken\.png cannot be read as an image"),
        (views.image[1][..., 0], pose, ValueError, r"capture 1: an image must be \(H, W, 3\)"),
    ]
    for image, c2w, error, message in cases:
        with pytest.raises(error, match=message):
            nbv.observe(image, c2w)
        assert len(nbv.poses) == 1 and len(nbv.session.observed) == 1
        np.testing.assert_array_equal(nbv.next_pose(), before)
    with pytest.raises(ValueError, match=r"the checkpoint's num_anchors is 48, the configuration asks for 108"):
        NextBestView.from_checkpoint(checkpoint, "pun", num_anchors=108)
    with pytest.raises(ValueError, match=r"the checkpoint's metric is 'psnr', the configuration asks for 'ssim'"):
        NextBestView.from_checkpoint(checkpoint, "pun", metric="ssim")
    with pytest.raises(ValueError, match="next-view chooses with one of"):
        NextBestView.from_checkpoint(checkpoint, "pun-oracle")


def _write_captures(folder: Path, images: list[np.ndarray], poses: np.ndarray, size: int = 64) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    frames = []
    for index, (image, pose) in enumerate(zip(images, poses, strict=True)):
        Image.fromarray(image).save(folder / f"capture_{index}.png")
        frames.append({"file_path": f"capture_{index}.png", "transform_matrix": pose.tolist()})
    k = intrinsics(30.0, size)
    (folder / "transforms.json").write_text(json.dumps({"w": size, "h": size, "fl_x": k[0, 0], "fl_y": k[1, 1],
                                                        "frames": frames}))  # fmt: skip


@pytest.mark.slow  # trains a tiny UPNet first
def test_next_view_command_with_one_capture_then_two(checkpoint, tiny_banks, tmp_path):
    from pun_lightning.app.cli import main

    views = BankEnvironment(find_banks(tiny_banks)[0]).bank.views
    frame = WorldFrame.from_up(centre=(0.2, 0.1, 0.5), radius_m=1.3, up=(0, 1.0, 0))  # a Y-up rig
    poses = frame.from_model(views.c2w[[0, 40]])
    captures = tmp_path / "captures"
    results = []
    for count in (1, 2):
        _write_captures(captures, list(views.image[[0, 40][:count]]), poses[:count])
        out = tmp_path / f"next_{count}.json"
        rig = ["--centre", "0.2", "0.1", "0.5", "--up", "0", "1", "0", "--num-candidates", "64"]
        assert main(["next-view", "--ckpt", checkpoint, "--captures", str(captures), "--out", str(out), *rig]) == 0
        result = json.loads(out.read_text())
        assert result["captures"] == count and len(result["frames"]) == 1 and result["radius"] == pytest.approx(1.3)
        results.append(np.asarray(result["frames"][0]["transform_matrix"]))
    for pose in results:
        assert np.isfinite(pose).all()
        frame.check_poses(pose[None], tolerance_deg=1e-3)  # looks at the centre
        assert np.linalg.norm(pose[:3, 3] - frame.centre) == pytest.approx(1.3)
    assert not np.allclose(results[0], results[1])
    uniform = tmp_path / "uniform.json"
    assert main(["next-view", "--method", "uniform", "--captures", str(captures), "--count", "3",
                 "--out", str(uniform), "--centre", "0.2", "0.1", "0.5", "--up", "0", "1", "0"]) == 0  # fmt: skip
    assert len(json.loads(uniform.read_text())["frames"]) == 3
    with pytest.raises(SystemExit, match="PUN's next choice depends on the image"):
        main(["next-view", "--ckpt", checkpoint, "--captures", str(captures), "--count", "2", *rig])
    (captures / "capture_1.png").unlink()
    with pytest.raises(SystemExit, match=r"1 of 2 images are missing, first .*capture_1\.png"):
        main(["next-view", "--ckpt", checkpoint, "--captures", str(captures), *rig])
    with pytest.raises(SystemExit, match=r"frame 0 is 1\.524 from the centre and frame 1 0\.8218, 1\.85x as far"):
        main(["next-view", "--ckpt", checkpoint, "--captures", str(captures)])  # the centre left at the origin


def test_reframing_a_wider_capture_and_a_rolled_camera_gives_the_training_view(tiny_banks):
    views = BankEnvironment(find_banks(tiny_banks)[0]).bank.views
    image, pose = views.image[7], views.c2w[7]
    k = intrinsics(30.0, 64)
    same = capture_views(image, pose, k, 64)
    np.testing.assert_array_equal(same.image[0], image)  # the training camera: taken as is
    wide = np.full((128, 128, 3), 255, np.uint8)
    wide[32:96, 32:96] = image  # the same focal length on a canvas twice as wide: a 2·atan(2·tan 15°) FOV
    reframed = capture_views(wide, pose, intrinsics(2 * np.degrees(np.arctan(2 * np.tan(np.radians(15)))), 128), 64)
    assert np.abs(reframed.image[0].astype(int) - image.astype(int)).max() <= 1
    # the camera turned 90° about its viewing axis (its right is the old up): what was at the top of the
    # image is now at the right, a clockwise turn of the image
    rolled = pose.copy()
    rolled[:3, :3] = pose[:3, :3] @ np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])
    unrolled = capture_views(np.rot90(image, k=-1).copy(), rolled, k, 64)
    assert np.abs(unrolled.image[0].astype(int) - image.astype(int)).max() <= 1
    np.testing.assert_allclose(unrolled.c2w[0], look_at_directions(pose[:3, 3], 2.732), atol=1e-9)
    assert torch.isinf(torch.as_tensor(unrolled.depth)).all()  # no depth from a capture


@pytest.mark.slow  # renders a mesh on demand, twice over
def test_the_own_captures_loop_with_blender_as_the_camera_matches_select(checkpoint, tmp_path):
    """docs/own_captures.md's loop: capture → next pose → capture, with Blender rendering a held-out mesh
    in a user's Y-up frame in centimetres; the views chosen are those of ``select`` on the same mesh and seed."""
    from data_gen.objects.mesh import write_ply
    from data_gen.objects.procedural import make_object
    from data_gen.settings import RenderSettings
    from pun_lightning import NextBestView
    from pun_lightning.app.blender_environment import BlenderEnvironment
    from pun_lightning.app.parts import load_model_umaps

    vertices, faces, _ = make_object("car", 1).merged()  # a held-out category
    mesh = write_ply(tmp_path / "car" / "c1.ply", vertices, faces)
    env = BlenderEnvironment(mesh, RenderSettings(resolution_px=64, samples=4))
    try:
        _, chosen = rollout(env, make_selector("pun", load_model_umaps(checkpoint)), num_views=4, seed=0,
                            num_candidates=64)  # fmt: skip
        frame = WorldFrame.from_up(centre=(10.0, 0.0, 30.0), radius_m=50.0, up=(0.0, 1.0, 0.0))

        def camera(c2w_user: np.ndarray) -> np.ndarray:  # the rig: an RGB photo at a pose in its frame
            return env.observe(normalize(frame.to_model(c2w_user)[:3, 3])[None]).image[0]

        nbv = NextBestView.from_checkpoint(checkpoint, "pun", centre=(10.0, 0.0, 30.0), radius=50.0,
                                           up=(0.0, 1.0, 0.0), seed=0, num_views=4, num_candidates=64,
                                           name=env.name)  # fmt: skip
        pose = frame.from_model(chosen.c2w[0])  # the first photo: here the one select starts from
        for _ in range(4):
            nbv.observe(camera(pose), pose)
            pose = nbv.next_pose()
    finally:
        env.close()
    np.testing.assert_allclose(frame.to_model(np.stack(nbv.poses)), chosen.c2w, atol=1e-9)
