"""Triangle meshes in numpy: the object representation shared by every object source.

A ``PartMesh`` is one material's triangles; an ``ObjectMesh`` is the parts of one object plus their
materials. Coordinates are in the world frame (Z up). ``normalized`` applies PROTOCOL §1: centre the
axis-aligned bounding box on the origin and scale its diagonal to 1.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np


@dataclasses.dataclass(frozen=True)
class Material:
    """A principled-BSDF material.

    Attributes:
        base_color: linear RGB in [0, 1].
        roughness: 0 (mirror-like) to 1 (matte).
        metallic: 0 or 1 in practice.
        texture: ``None`` or a procedural texture name in ``TEXTURES``, modulating the base colour.
        texture_scale: texture frequency in object space (cycles per unit length).
        texture_color: linear RGB of the texture's second colour.
    """

    base_color: tuple[float, float, float]
    roughness: float = 0.5
    metallic: float = 0.0
    texture: str | None = None
    texture_scale: float = 8.0
    texture_color: tuple[float, float, float] = (0.1, 0.1, 0.1)


#: Procedural textures the renderer knows (Blender shader nodes).
TEXTURES: tuple[str, ...] = ("checker", "noise", "wave", "brick")


@dataclasses.dataclass(frozen=True)
class PartMesh:
    """Triangles sharing one material: (V, 3) float64 vertices, (F, 3) int64 vertex indices."""

    vertices: np.ndarray
    faces: np.ndarray
    material_index: int = 0


@dataclasses.dataclass(frozen=True)
class ObjectMesh:
    """An object: its parts and the materials they index."""

    parts: tuple[PartMesh, ...]
    materials: tuple[Material, ...]

    def merged(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """All parts as one mesh: (V, 3) vertices, (F, 3) faces, (F,) material index per face."""
        vertices, faces, materials, offset = [], [], [], 0
        for part in self.parts:
            vertices.append(part.vertices)
            faces.append(part.faces + offset)
            materials.append(np.full(len(part.faces), part.material_index))
            offset += len(part.vertices)
        return np.concatenate(vertices), np.concatenate(faces), np.concatenate(materials)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(3,) minimum and maximum corners of the axis-aligned bounding box."""
        vertices = np.concatenate([part.vertices for part in self.parts])
        return vertices.min(axis=0), vertices.max(axis=0)

    def transformed(self, scale: float, offset: np.ndarray) -> ObjectMesh:
        """Every vertex ``v`` becomes ``scale · (v + offset)``."""
        parts = tuple(dataclasses.replace(part, vertices=scale * (part.vertices + offset)) for part in self.parts)
        return ObjectMesh(parts, self.materials)

    def normalized(self) -> ObjectMesh:
        """Bounding box centred on the origin with diagonal 1 (PROTOCOL §1)."""
        low, high = self.bounds()
        return self.transformed(1.0 / float(np.linalg.norm(high - low)), -(low + high) / 2.0)


def normalization(vertices: np.ndarray, source: str = "mesh") -> tuple[float, np.ndarray]:
    """``(scale, offset)`` with ``scale · (v + offset)`` centred and of bounding-box diagonal 1.

    Raises:
        ValueError: naming ``source``, when there are no vertices, a vertex is not finite, or all
            vertices coincide.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    if vertices.size == 0:
        raise ValueError(f"{source}: the mesh has no vertices")
    if not np.all(np.isfinite(vertices)):
        count = int(np.sum(~np.isfinite(vertices).all(axis=-1)))
        raise ValueError(f"{source}: {count} vertices have NaN or infinite coordinates")
    low, high = vertices.min(axis=0), vertices.max(axis=0)
    diagonal = float(np.linalg.norm(high - low))
    if diagonal <= 1e-12:
        raise ValueError(f"{source}: all vertices coincide (bounding-box diagonal {diagonal:g})")
    return 1.0 / diagonal, -(low + high) / 2.0


def y_up_to_z_up(vertices: np.ndarray) -> np.ndarray:
    """Convert Y-up coordinates (OBJ/glTF, ShapeNet) to Z-up: ``(x, y, z) → (x, −z, y)``.

    This is Blender's OBJ importer default (forward −Z, up Y), a +90° rotation about X.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    return np.stack([vertices[..., 0], -vertices[..., 2], vertices[..., 1]], axis=-1)


def write_ply(path: str | Path, vertices: np.ndarray, faces: np.ndarray) -> Path:
    """Write a binary little-endian PLY triangle mesh (for coverage and mesh metrics)."""
    path = Path(path)
    vertices = np.ascontiguousarray(vertices, dtype="<f4")
    faces = np.asarray(faces, dtype="<i4")
    header = (
        "ply\nformat binary_little_endian 1.0\n"
        f"element vertex {len(vertices)}\nproperty float x\nproperty float y\nproperty float z\n"
        f"element face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n"
    ).encode("ascii")
    face_records = np.empty(len(faces), dtype=[("count", "u1"), ("indices", "<i4", (3,))])
    face_records["count"] = 3
    face_records["indices"] = faces
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(path.name + ".tmp")
    with open(temporary, "wb") as stream:
        stream.write(header)
        stream.write(vertices.tobytes())
        stream.write(face_records.tobytes())
    temporary.replace(path)
    return path


def read_ply(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Read a PLY written by ``write_ply``: (V, 3) float32 vertices and (F, 3) int32 faces."""
    path = Path(path)
    data = path.read_bytes()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode("ascii").splitlines()
    counts = {line.split()[1]: int(line.split()[2]) for line in header if line.startswith("element")}
    offset = end
    vertices = np.frombuffer(data, dtype="<f4", count=3 * counts["vertex"], offset=offset).reshape(-1, 3)
    offset += vertices.nbytes
    records = np.frombuffer(
        data, dtype=[("count", "u1"), ("indices", "<i4", (3,))], count=counts["face"], offset=offset
    )
    return vertices, records["indices"].copy()
