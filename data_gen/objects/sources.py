"""Object sources: where the objects of a dataset come from, selected by name in the data config.

- ``procedural`` (default): the built-in generators of ``data_gen.objects.procedural``.
- ``shapenet``: a local ShapeNetCore v2 folder, ``<synset>/<model_id>/models/model_normalized.obj``
  (with its ``.mtl`` and textures under ``<model_id>/images/``). OBJ is Y up; it is converted to Z up.
- ``meshes``: any folder of OBJ/GLB/glTF/PLY/STL files, the category being the sub-folder name.
  OBJ and glTF are Y up by convention and converted; PLY and STL are taken as Z up.

A source lists ``ObjectRef`` records, sorted by category then instance id, so that instance lists
(and the splits hashed from them) are stable across machines.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Literal

from data_gen.objects.procedural import CATEGORIES
from pun_lightning.geometry import DEFAULT_OBJECT_SCALE

#: ShapeNetCore v2 synset ids of the categories this project knows.
SHAPENET_SYNSETS: dict[str, str] = {
    "02691156": "airplane",
    "02828884": "bench",
    "02933112": "cabinet",
    "02958343": "car",
    "03001627": "chair",
    "03211117": "display",
    "03636649": "lamp",
    "03691459": "loudspeaker",
    "04090263": "rifle",
    "04256520": "sofa",
    "04379243": "table",
    "04401088": "telephone",
    "04530566": "watercraft",
    "03797390": "mug",
    "02876657": "bottle",
    "02818832": "bed",
}
SHAPENET_CATEGORY_TO_SYNSET = {name: synset for synset, name in SHAPENET_SYNSETS.items()}

#: File suffixes the ``meshes`` source reads, and the up axis each format uses by convention.
MESH_SUFFIXES: dict[str, Literal["Y", "Z"]] = {".obj": "Y", ".glb": "Y", ".gltf": "Y", ".ply": "Z", ".stl": "Z"}


@dataclasses.dataclass(frozen=True, order=True)
class ObjectRef:
    """One object of a source.

    Attributes:
        category: category name (e.g. ``chair``).
        instance_id: unique within the category (ShapeNet model id, file stem, or ``proc-0007``).
        source: ``procedural``, ``shapenet`` or ``meshes``.
        path: the mesh file (None for procedural objects).
        index: procedural instance index (-1 otherwise).
        seed: procedural seed.
        up_axis: the file's up axis (``Y`` files are rotated to Z up on load).
        scale: the object's bounding-box diagonal in the world once loaded (it is centred and scaled to
            it; PROTOCOL §1: 2, the reference's unit diagonal ×2).
    """

    category: str
    instance_id: str
    source: str
    path: Path | None = None
    index: int = -1
    seed: int = 0
    up_axis: Literal["Y", "Z"] = "Z"
    scale: float = DEFAULT_OBJECT_SCALE

    @property
    def name(self) -> str:
        """``category/instance_id``, for messages and sample keys."""
        return f"{self.category}/{self.instance_id}"


class ObjectLoadError(RuntimeError):
    """An object could not be loaded; the message names the object, its file and the reason."""

    def __init__(self, ref: ObjectRef, reason: str):
        where = f"{ref.name}" + (f" ({ref.path})" if ref.path is not None else "")
        super().__init__(f"{where}: {reason}")
        self.ref = ref
        self.reason = reason


def _check_categories(categories: list[str] | None, known: list[str], where: str) -> list[str]:
    if categories is None:
        return sorted(known)
    unknown = sorted(set(categories) - set(known))
    if unknown:
        raise ValueError(f"{where}: unknown categories {unknown}; available: {sorted(known)}")
    return sorted(categories)


def procedural_objects(
    categories: list[str] | None = None, instances_per_category: int = 4, seed: int = 0
) -> list[ObjectRef]:
    """References to procedural instances ``0 .. instances_per_category − 1`` of each category."""
    chosen = _check_categories(categories, list(CATEGORIES), "procedural source")
    return [
        ObjectRef(category, f"proc-{index:04d}", "procedural", index=index, seed=seed)
        for category in chosen
        for index in range(instances_per_category)
    ]


def shapenet_objects(
    root: str | Path, categories: list[str] | None = None, max_per_category: int | None = None
) -> list[ObjectRef]:
    """References to the models of a ShapeNetCore v2 folder, sorted by model id within a category.

    Raises:
        FileNotFoundError: the folder, or the synset folder of a requested category, is missing.
    """
    root = Path(root)
    if not root.is_dir():
        raise FileNotFoundError(f"shapenet source: folder {root} does not exist")
    present = [SHAPENET_SYNSETS[d.name] for d in root.iterdir() if d.is_dir() and d.name in SHAPENET_SYNSETS]
    if categories is not None:
        missing = [c for c in categories if c in SHAPENET_CATEGORY_TO_SYNSET and c not in present]
        if missing:
            synsets = [SHAPENET_CATEGORY_TO_SYNSET[c] for c in missing]
            raise FileNotFoundError(f"shapenet source: {root} has no synset folder for {missing} (expected {synsets})")
        _check_categories(categories, list(SHAPENET_CATEGORY_TO_SYNSET), "shapenet source")
    refs = []
    for category in _check_categories(categories, present, "shapenet source"):
        synset_dir = root / SHAPENET_CATEGORY_TO_SYNSET[category]
        models = sorted(d for d in synset_dir.iterdir() if d.is_dir())[:max_per_category]
        refs += [
            ObjectRef(category, model.name, "shapenet", path=model / "models" / "model_normalized.obj", up_axis="Y")
            for model in models
        ]
    return refs


def mesh_folder_objects(root: str | Path, categories: list[str] | None = None) -> list[ObjectRef]:
    """References to ``<root>/<category>/**/<name>.<obj|glb|gltf|ply|stl>`` files.

    Raises:
        FileNotFoundError: the folder does not exist.
        ValueError: it holds no mesh file in a category sub-folder, or two files share a name.
    """
    root = Path(root)
    if not root.is_dir():
        raise FileNotFoundError(f"meshes source: folder {root} does not exist")
    present = sorted(d.name for d in root.iterdir() if d.is_dir())
    refs = []
    for category in _check_categories(categories, present, "meshes source"):
        files = sorted(p for p in (root / category).rglob("*") if p.suffix.lower() in MESH_SUFFIXES and p.is_file())
        ids = [str(p.relative_to(root / category).with_suffix("")) for p in files]
        duplicates = sorted({i for i in ids if ids.count(i) > 1})
        if duplicates:
            raise ValueError(
                f"meshes source: {root / category} has several files named {duplicates} (different formats?)"
            )
        refs += [
            ObjectRef(category, instance, "meshes", path=path, up_axis=MESH_SUFFIXES[path.suffix.lower()])
            for instance, path in zip(ids, files, strict=True)
        ]
    if not refs:
        raise ValueError(f"meshes source: {root} has no {'/'.join(MESH_SUFFIXES)} files in category sub-folders")
    return refs


def mesh_file_object(path: str | Path, category: str | None = None) -> ObjectRef:
    """A reference to one mesh file (category: the parent folder's name unless given).

    Raises:
        FileNotFoundError: the file does not exist.
        ValueError: its format is not one of ``MESH_SUFFIXES``.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"mesh file {path} does not exist")
    suffix = path.suffix.lower()
    if suffix not in MESH_SUFFIXES:
        raise ValueError(f"mesh file {path}: unknown format {suffix!r}; expected one of {sorted(MESH_SUFFIXES)}")
    return ObjectRef(category or path.parent.name, path.stem, "meshes", path=path, up_axis=MESH_SUFFIXES[suffix])
