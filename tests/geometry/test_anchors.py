"""HEALPix anchors, checked against values worked out from HEALPix's construction (PROTOCOL §1)."""

import numpy as np
import pytest

from pun_lightning.geometry import (
    angular_distance,
    canonical_anchors,
    check_nside,
    healpix_directions,
    nside_for_num_anchors,
    num_anchors,
    sample_area_uniform,
    view_anchors,
    view_rotations,
)

THIRTY_DEG = np.radians(30.0)


@pytest.mark.parametrize(("nside", "count"), [(1, 12), (2, 48), (3, 108)])
def test_anchor_counts(nside, count):
    assert num_anchors(nside) == count
    assert canonical_anchors(nside).shape == (count, 3)
    assert healpix_directions(nside).shape == (count, 3)
    assert nside_for_num_anchors(count) == nside


@pytest.mark.parametrize("nside", [1, 2, 3])
def test_canonical_anchor_zero_is_plus_z_and_set_is_unit(nside):
    anchors = canonical_anchors(nside)
    np.testing.assert_allclose(anchors[0], [0.0, 0.0, 1.0], atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(anchors, axis=1), 1.0, atol=1e-12)


def test_healpix_pixel_zero_is_in_the_north_cap_ring_order():
    # RING order, nside 2: pixel 0 has z = 1 - 1/(3·nside²) = 11/12 and φ = π/4 (first of 4 in ring 1).
    pixel0 = healpix_directions(2)[0]
    assert pixel0[2] == pytest.approx(11.0 / 12.0)
    assert np.arctan2(pixel0[1], pixel0[0]) == pytest.approx(np.pi / 4)


def test_nside2_anchor_46_is_the_antipode():
    # Pixel 0 sits at (θ0, π/4); its antipode (π − θ0, 5π/4) is the third pixel of the last ring
    # (pixels 44..47 at φ = π/4, 3π/4, 5π/4, 7π/4), i.e. pixel 46.
    anchors = canonical_anchors(2)
    np.testing.assert_allclose(anchors[46], [0.0, 0.0, -1.0], atol=1e-12)
    assert np.degrees(angular_distance(anchors[:1], anchors[46:47]))[0, 0] == pytest.approx(180.0, abs=1e-6)


def test_nside2_nearest_neighbour_spacing():
    anchors = canonical_anchors(2)
    angles = np.degrees(angular_distance(anchors, anchors))
    np.fill_diagonal(angles, np.inf)
    nearest = angles.min(axis=1)
    assert nearest.min() >= 27.6 - 0.05
    assert nearest.max() <= 29.4 + 0.05


def test_every_direction_has_one_to_five_anchors_within_30_degrees():
    directions = sample_area_uniform(50_000, seed=7)
    within = (angular_distance(directions, canonical_anchors(2)) < THIRTY_DEG).sum(axis=1)
    assert within.min() >= 1
    assert within.max() <= 5
    assert within.mean() == pytest.approx(3.2, abs=0.05)


def test_anchor_zero_of_a_view_is_the_view():
    views = sample_area_uniform(100, seed=1) * np.linspace(0.5, 3.0, 100)[:, None]  # any length
    anchors = view_anchors(views, nside=2)
    assert anchors.shape == (100, 48, 3)
    np.testing.assert_allclose(anchors[:, 0], views / np.linalg.norm(views, axis=1, keepdims=True), atol=1e-12)


def test_view_anchors_batch_over_leading_dimensions():
    views = sample_area_uniform(12, seed=2).reshape(3, 4, 3)
    batched = view_anchors(views, nside=1)
    assert batched.shape == (3, 4, 12, 3)
    np.testing.assert_allclose(batched[1, 2], view_anchors(views[1, 2], nside=1), atol=1e-14)


def test_view_at_plus_z_gets_the_canonical_set():
    np.testing.assert_allclose(view_anchors(np.array([0.0, 0.0, 5.0])), canonical_anchors(2), atol=1e-14)


def test_view_at_exact_minus_z_is_handled():
    rotation = view_rotations(np.array([0.0, 0.0, -1.0]))
    assert np.all(np.isfinite(rotation))
    # The documented choice: the half-turn about +Y.
    np.testing.assert_allclose(rotation, np.diag([-1.0, 1.0, -1.0]), atol=1e-15)
    anchors = view_anchors(np.array([0.0, 0.0, -2.0]))
    np.testing.assert_allclose(anchors[0], [0.0, 0.0, -1.0], atol=1e-15)
    np.testing.assert_allclose(anchors[46], [0.0, 0.0, 1.0], atol=1e-12)


def test_rotations_preserve_pairwise_angles_and_handedness():
    views = np.concatenate([sample_area_uniform(50, seed=3), [[0, 0, -1.0], [0, 0, 1.0], [0, 1e-9, -1.0]]])
    rotations = view_rotations(views)
    np.testing.assert_allclose(
        rotations @ np.swapaxes(rotations, 1, 2), np.broadcast_to(np.eye(3), rotations.shape), atol=1e-12
    )
    np.testing.assert_allclose(np.linalg.det(rotations), 1.0, atol=1e-12)
    canonical = canonical_anchors(2)
    reference = angular_distance(canonical, canonical)
    for anchors in view_anchors(views):
        np.testing.assert_allclose(angular_distance(anchors, anchors), reference, atol=1e-6)
        # Handedness: the triple product of three anchors keeps its sign.
        assert np.sign(np.dot(np.cross(anchors[1], anchors[2]), anchors[3])) == np.sign(
            np.dot(np.cross(canonical[1], canonical[2]), canonical[3])
        )


@pytest.mark.parametrize("bad", [0, -1, 2.5, "2", None, True])
def test_bad_nside_is_rejected_with_its_value(bad):
    with pytest.raises(ValueError, match="nside must be a positive integer") as error:
        check_nside(bad)
    assert repr(bad) in str(error.value)
    with pytest.raises(ValueError, match="nside"):
        canonical_anchors(bad)


def test_anchor_count_that_is_not_healpix_is_rejected():
    with pytest.raises(ValueError, match="50 is not a HEALPix anchor count"):
        nside_for_num_anchors(50)


def test_zero_length_view_direction_is_rejected():
    views = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    with pytest.raises(ValueError, match=r"view_directions: vector at index \(1,\) has zero length"):
        view_anchors(views)
