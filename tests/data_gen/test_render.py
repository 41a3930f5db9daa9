"""The Blender renderer with real bpy at small size: every category, file sources, geometry, errors."""

import dataclasses
import warnings

import numpy as np
import pytest

from data_gen import render  # needs bpy (tests/conftest.py fails the run without it)
from data_gen.objects.mesh import write_ply
from data_gen.objects.procedural import CATEGORIES
from data_gen.objects.sources import ObjectRef, mesh_folder_objects, procedural_objects, shapenet_objects
from pun_lightning.geometry import DEFAULT_RADIUS_M, canonical_anchors, look_at_directions, project, unproject

pytestmark = pytest.mark.blender

SIZE = 64


@pytest.fixture(scope="module")
def renderer():
    with render.BlenderRenderer(render.RenderSettings(resolution_px=SIZE, samples=4)) as instance:
        yield instance


def _write_obj(path, vertices, faces, mtl_name=None, texture=None):
    """An OBJ (and MTL) as a ShapeNet or Blender user would have it; vertices are written as given."""
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = []
    if mtl_name:
        lines += [f"mtllib {mtl_name}.mtl", f"usemtl {mtl_name}"]
        mtl = [f"newmtl {mtl_name}", "Kd 0.8 0.1 0.1"] + ([f"map_Kd {texture}"] if texture else [])
        (path.parent / f"{mtl_name}.mtl").write_text("\n".join(mtl) + "\n")
    lines += [f"v {x} {y} {z}" for x, y, z in vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    path.write_text("\n".join(lines) + "\n")
    return path


def _tall_box(height_axis: int):
    """A box 0.2 × 0.2 × 1.0 whose long side is along ``height_axis``, off-centre and unnormalised."""
    from data_gen.objects.primitives import box

    size = [0.4, 0.4, 0.4]
    size[height_axis] = 2.0
    return box((3.0, -1.0, 2.0), size)


def _check_frame(mask, where):
    assert mask.any(), f"{where}: empty render"
    border = np.concatenate([mask[0], mask[-1], mask[:, 0], mask[:, -1]])
    assert not border.any(), f"{where}: the object touches the frame border"
    rows, cols = np.nonzero(mask)
    centroid = np.array([rows.mean(), cols.mean()]) + 0.5
    assert np.all(np.abs(centroid - SIZE / 2) < SIZE * 0.2), f"{where}: off-centre ({centroid})"


@pytest.mark.slow  # 16 categories × 48 views
def test_at_scale_1_every_category_renders_centred_and_inside_the_frame_from_all_48_input_views(renderer):
    """``objects.scale: 1.0`` keeps whole objects in frame (at the default 2 some clip, as in the paper)."""
    poses = look_at_directions(canonical_anchors(2), DEFAULT_RADIUS_M)
    for ref in procedural_objects(list(CATEGORIES), instances_per_category=1, seed=0):
        renderer.load(dataclasses.replace(ref, scale=1.0))
        batch = renderer.render(poses)
        assert batch.rgba.shape == (48, SIZE, SIZE, 4) and batch.depth.shape == (48, SIZE, SIZE)
        for view, mask in enumerate(batch.mask):
            _check_frame(mask, f"{ref.name} view {view}")
        # White background, coloured object.
        np.testing.assert_allclose(batch.on_white[~batch.mask & (batch.rgba[..., 3] == 0)], 1.0)
        assert batch.on_white[batch.mask].std() > 0.01


def _surface_samples(vertices, faces, count, rng):
    """Area-weighted random points on a triangle mesh."""
    triangles = vertices[faces]
    area = np.linalg.norm(np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0]), axis=1)
    chosen = rng.choice(len(faces), size=count, p=area / area.sum())
    return np.einsum("nk,nkc->nc", rng.dirichlet(np.ones(3), size=count), triangles[chosen])


@pytest.mark.parametrize("scale", [1.0, 1.5, 2.0])
def test_a_unit_diagonal_cube_spans_the_pixels_that_the_field_of_view_and_radius_predict(renderer, tmp_path, scale):
    """Worked by hand: a cube of diagonal ``scale`` has side s = scale/√3; seen along +X from radius R its
    silhouette is its front face, at depth R − s/2, so it spans 2·f·(s/2)/(R − s/2) pixels with
    f = (W/2)/tan(15°). At 64 px: 28.2 px for scale 1, 45.0 for 1.5, and 64.0 (the whole frame: the
    NMR framing, tan 15° = (1/√3)/(1 + √3 − 1/√3)) for scale 2."""
    from data_gen.objects.sources import mesh_file_object
    from pun_lightning.geometry import focal_length_px

    half = 0.5 / np.sqrt(3)  # diagonal 1 before scaling
    corners = np.array([[x, y, z] for x in (-half, half) for y in (-half, half) for z in (-half, half)])
    hull = [[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1], [2, 3, 7], [2, 7, 6], [0, 2, 6],
            [0, 6, 4], [1, 5, 7], [1, 7, 3]]  # fmt: skip
    ref = dataclasses.replace(mesh_file_object(write_ply(tmp_path / "cube" / "c.ply", corners, np.array(hull))),
                              scale=scale)  # fmt: skip
    renderer.load(ref)
    vertices, _ = renderer.mesh_arrays()
    assert np.linalg.norm(np.ptp(vertices, axis=0)) == pytest.approx(scale, abs=1e-6)
    alpha = renderer.render(look_at_directions(np.array([[1.0, 0.0, 0.0]]), DEFAULT_RADIUS_M)).rgba[0, ..., 3]
    side = scale / np.sqrt(3)
    predicted = min(SIZE, 2 * focal_length_px(30.0, SIZE) * (side / 2) / (DEFAULT_RADIUS_M - side / 2))
    middle = SIZE // 2
    for measured in (alpha[middle - 1 : middle + 1].sum(axis=1), alpha[:, middle - 1 : middle + 1].sum(axis=0)):
        np.testing.assert_allclose(measured, predicted, atol=0.75)  # width (rows) and height (columns), in pixels
    if scale == 2.0:
        assert predicted == pytest.approx(64.0, abs=1e-3) and alpha.min() > 0.4  # the face fills the frame


def test_projection_and_depth_agree_with_the_geometry_core(renderer):
    import torch

    # At scale 1 every surface point projects inside the frame (at the default 2 the chair clips).
    renderer.load(dataclasses.replace(procedural_objects(["chair"], instances_per_category=1, seed=3)[0], scale=1.0))
    vertices, faces = renderer.mesh_arrays()
    points = _surface_samples(vertices, faces, 100_000, np.random.default_rng(0))
    directions = np.array([[1.0, -1.0, 0.8], [0.0, 0.0, 1.0], [-0.3, 0.9, -0.5]])
    batch = renderer.render(look_at_directions(directions, DEFAULT_RADIUS_M))
    for view in range(len(directions)):
        # Mesh → image: every surface point projects onto the object (alpha > 0; thin parts cover less
        # than half a pixel, so not always the 0.5 mask), and no Z-pass surface lies behind it.
        uv, depth = project(points, batch.c2w[view], batch.intrinsics)
        cols, rows = np.floor(uv).astype(int).T
        assert np.all((rows >= 1) & (rows < SIZE - 1) & (cols >= 1) & (cols < SIZE - 1))
        assert (batch.rgba[view][rows, cols, 3] > 0).mean() > 0.97
        z_pass = batch.depth[view]
        neighbourhood = np.stack([z_pass[rows + dr, cols + dc] for dr in (-1, 0, 1) for dc in (-1, 0, 1)])
        assert np.all(np.nanmin(np.where(np.isfinite(neighbourhood), neighbourhood, np.nan), axis=0) <= depth + 0.03)
        # Image → mesh: pixel centres un-projected with their Z-pass depth lie on the surface.
        finite = np.isfinite(z_pass)
        interior = finite.copy()
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                interior[1:-1, 1:-1] &= finite[1 + dr : SIZE - 1 + dr, 1 + dc : SIZE - 1 + dc]
        interior[[0, -1], :] = interior[:, [0, -1]] = False
        pixel_rows, pixel_cols = np.nonzero(interior)
        assert len(pixel_rows) > 50
        on_surface = unproject(
            np.stack([pixel_cols + 0.5, pixel_rows + 0.5], -1), z_pass[interior], batch.c2w[view], batch.intrinsics
        )
        distance = torch.cdist(torch.from_numpy(on_surface), torch.from_numpy(points)).min(dim=1).values
        assert distance.max() < 0.01, f"view {view}: un-projected depth is {distance.max():.4f} from the mesh"


def test_shapenet_layout_loads_converts_y_up_and_normalises(renderer, tmp_path):
    model = tmp_path / "02691156" / "a1b2" / "models" / "model_normalized.obj"
    vertices, faces = _tall_box(height_axis=1)  # tall along Y: Y up in the file
    texture = model.parent.parent / "images" / "texture0.png"
    texture.parent.mkdir(parents=True)
    from PIL import Image

    Image.fromarray(np.full((8, 8, 3), 200, np.uint8)).save(texture)
    _write_obj(model, vertices, faces, mtl_name="mat", texture="../images/texture0.png")
    (ref,) = shapenet_objects(tmp_path)
    loaded = renderer.load(ref)
    assert loaded.warnings == ()
    mesh_vertices, _ = renderer.mesh_arrays()
    extent = mesh_vertices.max(0) - mesh_vertices.min(0)
    assert np.linalg.norm(extent) == pytest.approx(2.0, abs=1e-6)  # the default object scale
    np.testing.assert_allclose((mesh_vertices.max(0) + mesh_vertices.min(0)) / 2, 0.0, atol=1e-6)
    assert np.argmax(extent) == 2, "a Y-up file's tall axis must become Z"
    renderer.load(dataclasses.replace(ref, scale=1.0))  # whole in frame (at scale 2 the tall box clips)
    batch = renderer.render(look_at_directions(np.array([[1.0, 0.0, 0.0]])))
    _check_frame(batch.mask[0], ref.name)
    rows, cols = np.nonzero(batch.mask[0])
    assert np.ptp(rows) > 2 * np.ptp(cols), "seen from the side, the object stands upright"


def test_mesh_folder_formats_load_and_render(renderer, tmp_path):
    vertices, faces = _tall_box(height_axis=2)
    write_ply(tmp_path / "pillar" / "ply_pillar.ply", vertices, faces)
    # The OBJ holds the same pillar in Y-up coordinates: (x, y, z) → (x, z, −y).
    _write_obj(tmp_path / "pillar" / "obj_pillar.obj", vertices[:, [0, 2, 1]] * [1, 1, -1], faces)
    facets = ["facet normal 0 0 0\nouter loop\n" + "".join(f"vertex {x} {y} {z}\n" for x, y, z in vertices[f])
              + "endloop\nendfacet" for f in faces]  # fmt: skip
    stl = ["solid s", *facets, "endsolid s"]
    (tmp_path / "pillar" / "stl_pillar.stl").write_text("\n".join(stl) + "\n")
    refs = mesh_folder_objects(tmp_path)
    assert [r.instance_id for r in refs] == ["obj_pillar", "ply_pillar", "stl_pillar"]
    for ref in refs:
        renderer.load(dataclasses.replace(ref, scale=1.0))  # whole in frame
        mesh_vertices, _ = renderer.mesh_arrays()
        extent = mesh_vertices.max(0) - mesh_vertices.min(0)
        assert np.argmax(extent) == 2, f"{ref.name}: must stand along Z"
        assert np.linalg.norm(extent) == pytest.approx(1.0, abs=1e-6)
        _check_frame(renderer.render(look_at_directions(np.array([[0.0, -1.0, 0.3]]))).mask[0], ref.name)


def test_glb_from_blenders_own_exporter_loads(renderer, tmp_path):
    import bpy

    renderer.load(procedural_objects(["lamp"], instances_per_category=1)[0])
    expected = renderer.mesh_arrays()[0]
    path = tmp_path / "lamp" / "exported.glb"
    path.parent.mkdir()
    bpy.ops.export_scene.gltf(filepath=str(path), export_format="GLB", export_cameras=False, export_lights=False)
    (ref,) = mesh_folder_objects(tmp_path)
    renderer.load(ref)
    vertices = renderer.mesh_arrays()[0]
    # glTF is Y up on disk; the round trip through Blender's exporter and our importer is the identity.
    np.testing.assert_allclose(vertices.min(0), expected.min(0), atol=1e-4)
    np.testing.assert_allclose(vertices.max(0), expected.max(0), atol=1e-4)
    renderer.load(dataclasses.replace(ref, scale=1.0))  # whole in frame (the lamp clips at scale 2)
    _check_frame(renderer.render(look_at_directions(np.array([[1.0, 1.0, 0.5]]))).mask[0], ref.name)


def test_export_mesh_is_centred_at_the_object_scale(renderer, tmp_path):
    from data_gen.objects.mesh import read_ply

    renderer.load(procedural_objects(["mug"], instances_per_category=1)[0])
    vertices, faces = read_ply(renderer.export_mesh(tmp_path / "mug.ply"))
    assert np.linalg.norm(vertices.max(0) - vertices.min(0)) == pytest.approx(2.0, abs=1e-5)
    np.testing.assert_allclose((vertices.max(0) + vertices.min(0)) / 2, 0.0, atol=1e-5)
    assert len(faces) > 100


def test_broken_objects_give_clear_errors_and_the_run_continues(renderer, tmp_path):
    broken = tmp_path / "broken"
    _write_obj(broken / "no_faces.obj", [(0, 0, 0), (1, 0, 0), (0, 1, 0)], [])
    write_ply(broken / "nan.ply", np.array([[0, 0, 0], [np.nan, 0, 0], [0, 1, 0]]), np.array([[0, 1, 2]]))
    (broken / "garbage.glb").write_bytes(b"this is not a glTF file")
    refs = [
        ObjectRef("x", "missing", "meshes", path=broken / "missing.obj", up_axis="Y"),
        ObjectRef("x", "no_faces", "meshes", path=broken / "no_faces.obj", up_axis="Y"),
        ObjectRef("x", "nan", "meshes", path=broken / "nan.ply"),
        ObjectRef("x", "garbage", "meshes", path=broken / "garbage.glb", up_axis="Y"),
        ObjectRef("x", "format", "meshes", path=broken / "no_faces.xyz"),
        procedural_objects(["bottle"], instances_per_category=1)[0],
    ]
    (broken / "no_faces.xyz").write_text("1 2 3\n")
    failures = []
    with pytest.warns(UserWarning):
        rendered = list(
            render.render_objects(renderer, refs, look_at_directions(np.array([[0.0, 0.0, 1.0]])), failures)
        )
    assert [loaded.ref.name for loaded, _ in rendered] == ["bottle/proc-0000"]
    reasons = {failure.ref.instance_id: failure.reason for failure in failures}
    assert "missing.obj): file not found" in reasons["missing"]
    assert "no faces" in reasons["no_faces"]
    assert "NaN or infinite" in reasons["nan"] and str(broken / "nan.ply") in reasons["nan"]
    assert "importer failed" in reasons["garbage"] or "importer returned" in reasons["garbage"]
    assert "unreadable format '.xyz'" in reasons["format"]


def test_missing_texture_renders_with_the_material_colour_and_a_warning(renderer, tmp_path):
    vertices, faces = _tall_box(height_axis=1)
    path = _write_obj(tmp_path / "lost" / "lost.obj", vertices, faces, mtl_name="red", texture="gone.png")
    ref = ObjectRef("pillar", "lost", "meshes", path=path, up_axis="Y")
    with pytest.warns(UserWarning, match="gone.png.*missing; rendering with the material colour"):
        loaded = renderer.load(ref)
    assert len(loaded.warnings) == 1
    batch = renderer.render(look_at_directions(np.array([[1.0, -1.0, 0.5]])))
    colour = batch.rgba[0][batch.mask[0], :3].mean(axis=0)
    assert colour[0] > 2 * colour[1], f"expected the red material colour, got {colour}"


def test_lighting_presets_and_colour_spaces():
    poses = look_at_directions(np.array([[1.0, -1.0, 1.0]]))
    ref = procedural_objects(["sofa"], instances_per_category=1)[0]
    results = {}
    for lighting in ("default", "num_light"):
        with render.BlenderRenderer(render.RenderSettings(resolution_px=32, samples=4, lighting=lighting)) as instance:
            instance.load(ref)
            results[lighting] = instance.render(poses)
    lit = {name: batch.rgba[0][batch.mask[0], :3].mean() for name, batch in results.items()}
    assert lit["num_light"] > lit["default"] + 0.05
    with pytest.raises(ValueError, match="unknown preset 'studio'"):
        render.RenderSettings(lighting="studio")


def test_gpu_request_without_a_gpu_is_an_error():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            instance = render.BlenderRenderer(render.RenderSettings(resolution_px=16, samples=1, device="GPU"))
        except render.RenderDeviceError as error:
            assert "finds no GPU" in str(error)
        else:  # a machine with a GPU: it must render
            with instance:
                instance.load(procedural_objects(["mug"], instances_per_category=1)[0])
                assert instance.render(look_at_directions(np.array([[0.0, -1.0, 0.0]]))).mask.any()


def test_another_sample_count_is_really_rendered_and_the_settings_come_back():
    """Persistent data ignores a change of cycles.samples (the frames stay bit for bit the same), so
    ``render(samples=...)`` must drop it for those frames, and the next default renders must equal the
    earlier ones. (A renderer of its own: the tests above built others, and bpy has one scene.)"""
    from data_gen.objects.sources import procedural_objects
    from pun_lightning.geometry import eval_c2w

    poses = eval_c2w(2.732)[:3]
    with render.BlenderRenderer(render.RenderSettings(resolution_px=32, samples=4)) as renderer:
        renderer.load(procedural_objects(["bench"], instances_per_category=1)[0])
        before = renderer.render(poses).on_white
        clean = renderer.render(poses, samples=64).on_white
        cleaner = renderer.render(poses, samples=256).on_white
        np.testing.assert_array_equal(renderer.render(poses).on_white, before)  # back to the settings' 4 samples
        with pytest.raises(ValueError, match="samples must be positive"):
            renderer.render(poses, samples=0)

    def error(a, b):
        return float(np.mean((a - b) ** 2))

    assert error(clean, cleaner) < error(before, cleaner) / 4  # 16× the samples: much less noise
