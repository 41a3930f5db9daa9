"""The view-complexity measures (data_gen.complexity_measures) on images whose values are known by hand."""

import math

import numpy as np
import pytest

from data_gen.complexity_measures import anchor_complexity, geometry_measures, image_measures
from pun_lightning.formats.shards import COMPLEXITY_MEASURES
from pun_lightning.geometry import intrinsics, look_at_directions
from pun_lightning.views import Views


def _step_image() -> np.ndarray:
    """8 × 8: black on the left half, white on the right (an edge between columns 3 and 4)."""
    image = np.zeros((8, 8, 3))
    image[:, 4:] = 1.0
    return image


def test_the_image_measures_of_a_step_edge_worked_by_hand():
    values = image_measures(_step_image())
    # Sobel (scikit-image: the 3×3 kernels / 4, magnitude √((h² + v²)/2)): the two columns beside the
    # edge see 0 on one side and 255 on the other, |(255 − 0)·(1 + 2 + 1)/4| = 255, magnitude 255/√2;
    # every other pixel 0. Mean over the 64 pixels (each channel alike): 16 · (255/√2) / 64.
    assert values["color_grad"] == pytest.approx(16 * 255 / math.sqrt(2) / 64)
    # Half the values 0, half 255: one bit.
    assert values["color_entropy"] == pytest.approx(1.0)
    # The 3×3 Laplacian 4·x − (4 neighbours): −255 left of the edge, +255 right of it, 0 elsewhere.
    assert values["laplacian_energy"] == pytest.approx(16 * 255**2 / 64)
    flat = image_measures(np.full((8, 8, 3), 0.5))
    assert flat == {"color_grad": 0.0, "color_entropy": 0.0, "laplacian_energy": 0.0}
    # one channel alone: a third of the gradient and of the energy; values 0 and 255 of 192: 0.65 bits
    red = np.zeros((8, 8, 3))
    red[:, 4:, 0] = 1.0
    one = image_measures(red)
    assert one["color_grad"] == pytest.approx(values["color_grad"] / 3)
    assert one["laplacian_energy"] == pytest.approx(values["laplacian_energy"] / 3)
    assert one["color_entropy"] == pytest.approx(-(5 / 6) * math.log2(5 / 6) - (1 / 6) * math.log2(1 / 6))


def test_the_geometry_measures_of_a_plane_and_a_depth_step_worked_by_hand():
    c2w = look_at_directions(np.array([0.0, 0.0, 1.0]), 2.732)
    k = intrinsics(30.0, 8)
    plane = geometry_measures(np.full((8, 8), 2.0), c2w, k)
    assert plane["depth_grad_var"] == 0.0
    assert plane["normal_roughness"] == pytest.approx(0.0, abs=1e-12)
    # Depth 2 left of column 4, 3 from it: Sobel 1/√2 on the two columns beside the step. Over the 6 × 6
    # interior (pixels whose 3×3 is object), 12 of 36 pixels have it: variance 1/3·1/2 − (1/3·1/√2)².
    step = np.full((8, 8), 2.0)
    step[:, 4:] = 3.0
    values = geometry_measures(step, c2w, k)
    assert values["depth_grad_var"] == pytest.approx(1 / 6 - 1 / 18)
    assert values["normal_roughness"] > 0.01  # the normals turn where the surface jumps
    # Canny (σ 1) on the depth scaled to [0, 1]: the smoothed step's gradient is equal on the two columns
    # beside it, so both survive non-maximum suppression; the border rows are never edges: 2 × 6 of 64.
    assert values["edge_density"] == pytest.approx(12 / 64)
    assert plane["edge_density"] == 0.0
    # a background pixel is never read: the plane with a hole in its corner is still smooth
    holed = np.full((12, 12), 2.0)
    holed[:2, :2] = np.inf
    assert geometry_measures(holed, c2w, intrinsics(30.0, 12))["normal_roughness"] == pytest.approx(0.0, abs=1e-12)
    empty = geometry_measures(np.full((8, 8), np.inf), c2w, k)
    assert empty == {"normal_roughness": 0.0, "depth_grad_var": 0.0, "edge_density": 0.0}


def test_anchor_complexity_stacks_the_six_measures_in_the_release_order():
    rgba = np.concatenate([_step_image(), np.ones((8, 8, 1))], axis=-1)[None].repeat(2, axis=0).astype(np.float32)
    depth = np.full((2, 8, 8), 2.0, np.float32)
    depth[1, :, 4:] = 3.0
    views = Views(
        look_at_directions(np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]), 2.732), rgba, depth, intrinsics(30.0, 8)
    )
    values = anchor_complexity(views)
    assert values.shape == (6, 2) and values.dtype == np.float64
    row = {name: values[index] for index, name in enumerate(COMPLEXITY_MEASURES)}
    assert row["color_grad"] == pytest.approx([16 * 255 / math.sqrt(2) / 64] * 2)
    assert row["depth_grad_var"] == pytest.approx([0.0, 1 / 6 - 1 / 18])


def test_the_measures_of_a_stack_are_each_renders_own_to_the_bit():
    """``anchor_complexity`` filters the K renders at once; each value is the one-image functions' exactly
    (the dataset's ``complexity`` members did not change when it did)."""
    rng = np.random.default_rng(0)
    count, size = 6, 24
    yy, xx = np.mgrid[:size, :size]
    depth = np.full((count, size, size), np.inf, np.float32)
    rgba = np.ones((count, size, size, 4), np.float32)
    for index in range(count):  # blobs of random colour, alpha and depth; one render is empty
        centre, radius = rng.uniform(6, 18, 2), rng.uniform(4, 9)
        inside = (yy - centre[0]) ** 2 + (xx - centre[1]) ** 2 < radius**2
        if index == count - 1:
            inside[:] = False
        depth[index][inside] = 2.0 + rng.uniform(-0.4, 0.4, inside.sum())
        rgba[index][inside] = rng.uniform(0, 1, (inside.sum(), 4))
        rgba[index][~inside, 3] = 0.0
    directions = rng.normal(size=(count, 3))
    views = Views(look_at_directions(directions / np.linalg.norm(directions, axis=1, keepdims=True), 2.732), rgba,
                  depth, intrinsics(30.0, size))  # fmt: skip
    expected = []
    for index in range(count):
        one = {**image_measures(views.on_white[index]),
               **geometry_measures(views.depth[index], views.c2w[index], views.intrinsics)}  # fmt: skip
        expected.append([one[name] for name in COMPLEXITY_MEASURES])
    np.testing.assert_array_equal(anchor_complexity(views), np.asarray(expected).T)
