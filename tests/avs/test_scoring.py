"""Coverage by ray casting, the fused-point backbone, and the mesh metrics."""

import numpy as np
import pytest

from pun_lightning.avs.scoring import Coverage, Scorer, sample_surface, surface_metrics
from pun_lightning.geometry import intrinsics, look_at_directions, scaled_intrinsics


def cube(half=0.29):
    corners = np.array([[x, y, z] for x in (-half, half) for y in (-half, half) for z in (-half, half)], float)
    faces = []
    for axis in range(3):
        for side in (0, 1):
            quad = [i for i in range(8) if (i >> (2 - axis)) & 1 == side]  # the 4 corners on this face
            a, b, c, d = quad[0], quad[1], quad[3], quad[2]  # in cyclic order
            faces += [[a, b, c], [a, c, d]]
    return corners, np.array(faces)


def test_cube_seen_from_its_six_face_normals_is_fully_covered_and_from_one_at_most_half():
    vertices, faces = cube()
    coverage = Coverage(vertices, faces)
    k = intrinsics(30.0, 64)
    normals = np.concatenate([np.eye(3), -np.eye(3)])
    seen = np.zeros(len(faces), bool)
    for pose in look_at_directions(normals):
        seen |= coverage.visible_faces(pose, k, 64, 64)
    assert coverage.scores(seen) == {"vis": 1.0, "vis_a": pytest.approx(1.0)}
    one = coverage.scores(coverage.visible_faces(look_at_directions(np.array([[1.0, 0, 0]]))[0], k, 64, 64))
    assert one["vis"] <= 0.5 and one["vis_a"] <= 0.5
    assert one["vis"] == pytest.approx(2 / 12)  # one face: its two triangles, nothing else


def test_a_face_smaller_than_a_pixel_is_seen_when_rays_are_dense_enough():
    """Vis counts faces some ray hits: a 6 mm triangle on the optical axis falls between the pixel rays
    of a 64 px camera (they pass 1 cm off the axis) and is hit by those of the same camera at 512 px."""
    vertices, faces = cube()
    tiny = np.array([[0.30, -0.003, -0.003], [0.30, 0.003, -0.003], [0.30, 0.0, 0.004]])
    coverage = Coverage(np.concatenate([vertices, tiny]), np.concatenate([faces, [[8, 9, 10]]]))
    pose = look_at_directions(np.array([[1.0, 0, 0]]))[0]
    coarse = intrinsics(30.0, 64)
    assert not coverage.visible_faces(pose, coarse, 64, 64)[-1]
    assert coverage.visible_faces(pose, scaled_intrinsics(coarse, 64, 512), 512, 512)[-1]
    np.testing.assert_allclose(scaled_intrinsics(coarse, 64, 512), intrinsics(30.0, 512))


def test_occluded_faces_are_not_covered():
    vertices, faces = cube()
    inner_v, inner_f = cube(0.1)  # a cube inside the cube: never visible from outside
    both_v = np.concatenate([vertices, inner_v])
    both_f = np.concatenate([faces, inner_f + len(vertices)])
    coverage = Coverage(both_v, both_f)
    k = intrinsics(30.0, 48)
    seen = np.zeros(len(both_f), bool)
    for pose in look_at_directions(np.concatenate([np.eye(3), -np.eye(3)])):
        seen |= coverage.visible_faces(pose, k, 48, 48)
    assert seen[:12].all() and not seen[12:].any()


def test_surface_metrics_are_zero_distance_for_the_surface_itself_and_grow_with_an_offset():
    vertices, faces = cube()
    surface = sample_surface(vertices, faces, 4000, seed=0)
    assert np.abs(surface).max() <= 0.29 + 1e-9
    same = surface_metrics(sample_surface(vertices, faces, 20000, seed=1), surface, cr_threshold=0.02)
    assert same["acc"] < 0.015 and same["comp"] < 0.008 and same["cr"] > 0.95  # spacing of 4,000 samples: ~0.02
    shifted = surface_metrics(surface + np.array([0.05, 0, 0]), surface, cr_threshold=0.01)
    assert shifted["acc"] > 0.02 and shifted["cr"] < 0.6
    assert surface_metrics(np.zeros((0, 3)), surface)["cr"] == 0.0


@pytest.mark.blender
@pytest.mark.slow  # 8-14 s: the slow tier (CI runs it), so that the default tier stays under 3 minutes
def test_fused_reconstruction_from_all_eval_views_beats_two_views(tiny_banks):
    from pun_lightning.avs.environment import BankEnvironment
    from pun_lightning.formats.banks import find_banks

    for path in find_banks(tiny_banks):
        env = BankEnvironment(path)
        scores = Scorer(env.eval_views(), *env.mesh()).score(env.eval_views(), [2, 40])
        assert scores[40]["psnr"] > scores[2]["psnr"]
        at_view_resolution = Scorer(env.eval_views(), *env.mesh(), coverage_px=None).score(env.eval_views(), [40])
        assert at_view_resolution[40]["vis"] <= scores[40]["vis"]  # 64 px rays miss small faces
        assert scores[40]["vis"] > scores[2]["vis"] and scores[40]["cr"] > scores[2]["cr"]
        assert 0 < scores[2]["vis"] < 1 and 0 < scores[40]["vis_a"] <= 1
        for k in (2, 40):  # the reference's PSNR, of the MSE pooled over the 40 views, is at most the mean of PSNRs
            assert scores[k]["psnr_pooled"] <= scores[k]["psnr"]
        vertices, _ = env.mesh()
        diagonal = np.linalg.norm(vertices.max(0) - vertices.min(0))
        assert diagonal == pytest.approx(2.0, abs=1e-4)  # the banks' objects are at the default scale 2
        assert Scorer(env.eval_views(), *env.mesh(), cr_threshold=0.01).cr_distance == pytest.approx(0.01 * diagonal)


def test_completion_ratio_does_not_change_with_the_object_size():
    rng = np.random.default_rng(0)
    vertices, faces = cube()
    surface = sample_surface(vertices, faces, 2000, 0)
    points = surface + rng.normal(0, 0.004, surface.shape)
    for scale in (1.0, 2.0, 3.5):
        diagonal = np.linalg.norm(np.ptp(vertices * scale, axis=0))
        values = surface_metrics(points * scale, surface * scale, 0.01 * diagonal)
        assert values["cr"] == pytest.approx(
            surface_metrics(points, surface, 0.01 * np.linalg.norm(np.ptp(vertices, axis=0)))["cr"]
        )
        assert values["acc"] == pytest.approx(scale * surface_metrics(points, surface, 1.0)["acc"])  # world units


@pytest.mark.blender
@pytest.mark.slow  # 7-13 s, as above
def test_carving_punches_no_holes_inside_the_silhouettes_of_the_eval_views(tiny_banks):
    """Surfaces seen at a grazing angle from one input land on that input's outline. Testing only the
    drawn depth against the silhouettes (``carve_depth_slack = 0``, the old rule) clears them: on these
    objects it adds holes to 3.0–3.4 % of the interior. Rendered from the eval views at the eval poses,
    carving must add (almost) none to what the uncarved render has."""
    from scipy.ndimage import binary_erosion

    from pun_lightning.avs.environment import BankEnvironment
    from pun_lightning.avs.fused_points import FusedPoints
    from pun_lightning.formats.banks import find_banks

    def holes(image, truth):  # white where the truth is dark, inside the (eroded) silhouette
        inside = np.stack([binary_erosion(a >= 0.999, iterations=2) for a in truth.rgba[..., 3]])
        return ((image.min(axis=-1) > 0.98) & (truth.on_white.min(axis=-1) < 0.9))[inside].mean()

    added = []
    for path in find_banks(tiny_banks):
        truth = BankEnvironment(path).eval_views()
        size = truth.rgba.shape[1:3]
        reconstruction = FusedPoints().fit(truth)
        image = reconstruction.render(truth.c2w, truth.intrinsics, *size)
        uncarved = FusedPoints(carve=False).fit(truth).render(truth.c2w, truth.intrinsics, *size)
        added.append(holes(image, truth) - holes(uncarved, truth))
        reconstruction.carve_batch = 5_000  # carving in many small batches gives the same images
        np.testing.assert_array_equal(reconstruction.render(truth.c2w[:8], truth.intrinsics, *size), image[:8])
    assert max(added) < 0.005, added
