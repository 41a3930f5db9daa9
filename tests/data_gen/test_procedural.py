"""Procedural objects: determinism, normalisation, variety, and errors (no Blender needed)."""

import numpy as np
import pytest

from data_gen.objects.mesh import TEXTURES, read_ply, write_ply, y_up_to_z_up
from data_gen.objects.procedural import CATEGORIES, make_object

SHAPENET_LIKE = {"airplane", "bench", "cabinet", "car", "chair", "display", "lamp", "loudspeaker", "rifle",
                 "sofa", "table", "telephone", "watercraft"}  # fmt: skip


def test_at_least_the_13_shapenet_categories():
    assert SHAPENET_LIKE <= set(CATEGORIES)
    assert len(CATEGORIES) >= 13


@pytest.mark.parametrize("category", CATEGORIES)
def test_instances_are_deterministic_normalised_and_varied(category):
    first = make_object(category, 3, seed=1)
    again = make_object(category, 3, seed=1)
    for a, b in zip(first.parts, again.parts, strict=True):
        np.testing.assert_array_equal(a.vertices, b.vertices)
    low, high = first.bounds()
    assert np.linalg.norm(high - low) == pytest.approx(1.0)
    np.testing.assert_allclose((low + high) / 2, 0.0, atol=1e-12)
    vertices, faces, material_index = first.merged()
    assert faces.max() < len(vertices) and faces.min() >= 0
    assert material_index.max() < len(first.materials)
    # Variety: bounding-box proportions and part counts differ across instances and seeds.
    extents = [np.subtract(*make_object(category, i, seed=0).bounds()[::-1]) for i in range(8)]
    assert np.ptp(np.array(extents), axis=0).max() > 0.03
    assert not np.array_equal(
        make_object(category, 0, seed=0).merged()[0], make_object(category, 0, seed=1).merged()[0]
    )


def test_materials_vary_with_some_textures_and_gloss():
    materials = [m for c in CATEGORIES for i in range(6) for m in make_object(c, i).materials]
    textures = {m.texture for m in materials}
    assert len(textures - {None}) >= 3 and textures - {None} <= set(TEXTURES)
    assert min(m.roughness for m in materials) < 0.2  # some glossy surfaces
    assert len({m.base_color for m in materials}) > len(materials) // 2


def test_closed_primitives_have_outward_faces():
    # The signed volume of a closed mesh with outward faces is positive.
    vertices, faces, _ = make_object("mug", 0).merged()
    tri = vertices[faces]
    volume = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6
    assert volume > 0


def test_unknown_category_and_bad_index():
    with pytest.raises(ValueError, match="unknown procedural category 'spaceship'; known: airplane"):
        make_object("spaceship", 0)
    with pytest.raises(ValueError, match="non-negative"):
        make_object("chair", -1)


def test_y_up_conversion_and_ply_round_trip(tmp_path):
    np.testing.assert_allclose(y_up_to_z_up(np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])), [[0, 0, 1], [0, -1, 0]])
    vertices, faces, _ = make_object("table", 1).merged()
    read_vertices, read_faces = read_ply(write_ply(tmp_path / "t.ply", vertices, faces))
    np.testing.assert_allclose(read_vertices, vertices, atol=1e-6)
    np.testing.assert_array_equal(read_faces, faces)
