"""Object sources: ShapeNet-layout and mesh folders made by the tests, and their errors."""

import pytest

from data_gen.objects.sources import SHAPENET_SYNSETS, mesh_folder_objects, procedural_objects, shapenet_objects


def _touch(path):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("v 0 0 0\n")
    return path


def test_synset_table_covers_the_13_categories():
    names = set(SHAPENET_SYNSETS.values())
    assert {"airplane", "car", "chair", "watercraft", "rifle", "telephone"} <= names
    assert SHAPENET_SYNSETS["02691156"] == "airplane" and SHAPENET_SYNSETS["03001627"] == "chair"


def test_procedural_refs_are_sorted_and_counted():
    refs = procedural_objects(["mug", "chair"], instances_per_category=3, seed=5)
    assert [r.name for r in refs] == [f"{c}/proc-000{i}" for c in ("chair", "mug") for i in range(3)]
    assert all(r.seed == 5 for r in refs)
    with pytest.raises(ValueError, match="unknown categories \\['robot'\\]"):
        procedural_objects(["robot"])


def test_shapenet_listing(tmp_path):
    for model in ("b2", "a1"):
        _touch(tmp_path / "02691156" / model / "models" / "model_normalized.obj")
    _touch(tmp_path / "03001627" / "c3" / "models" / "model_normalized.obj")
    refs = shapenet_objects(tmp_path)
    assert [r.name for r in refs] == ["airplane/a1", "airplane/b2", "chair/c3"]
    assert all(r.up_axis == "Y" for r in refs)
    assert [r.name for r in shapenet_objects(tmp_path, ["airplane"], max_per_category=1)] == ["airplane/a1"]
    with pytest.raises(FileNotFoundError, match="no synset folder for \\['car'\\] \\(expected \\['02958343'\\]\\)"):
        shapenet_objects(tmp_path, ["car"])
    with pytest.raises(FileNotFoundError, match="does not exist"):
        shapenet_objects(tmp_path / "absent")


def test_mesh_folder_listing(tmp_path):
    _touch(tmp_path / "vase" / "tall.obj")
    _touch(tmp_path / "vase" / "sub" / "wide.stl")
    _touch(tmp_path / "rock" / "r.ply")
    (tmp_path / "rock" / "notes.txt").write_text("not a mesh")
    refs = mesh_folder_objects(tmp_path)
    assert [(r.name, r.up_axis) for r in refs] == [("rock/r", "Z"), ("vase/sub/wide", "Z"), ("vase/tall", "Y")]
    _touch(tmp_path / "vase" / "tall.glb")
    with pytest.raises(ValueError, match="several files named \\['tall'\\]"):
        mesh_folder_objects(tmp_path, ["vase"])
    empty = tmp_path / "empty"
    (empty / "cat").mkdir(parents=True)
    with pytest.raises(ValueError, match="has no"):
        mesh_folder_objects(empty)
