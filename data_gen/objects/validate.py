"""Checks on mesh files before Blender imports them.

Blender's OBJ, PLY and STL importers silently replace NaN coordinates with 0 and OBJ importers skip
missing textures with a log line only, so a broken file would render as a plausible wrong object.
These scanners read the raw vertex coordinates and material references so that such files are
reported instead (``data_gen.render`` turns the messages into ``ObjectLoadError``\\s and warnings).
"""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import numpy as np

_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
    "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}  # fmt: skip


def non_finite_vertex_count(path: str | Path) -> int:
    """Number of vertices with a NaN or infinite coordinate in an OBJ, PLY or STL file (0 for others)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".obj":
        vertices = _obj_vertices(path)
    elif suffix == ".ply":
        vertices = _ply_vertices(path)
    elif suffix == ".stl":
        vertices = _stl_vertices(path)
    else:
        return 0
    return int(np.sum(~np.isfinite(vertices).all(axis=-1))) if vertices.size else 0


def _obj_vertices(path: Path) -> np.ndarray:
    rows = [line.split()[1:4] for line in path.read_text(errors="replace").splitlines() if line.startswith("v ")]
    return np.array(rows, dtype=np.float64).reshape(-1, 3) if rows else np.zeros((0, 3))


def _stl_vertices(path: Path) -> np.ndarray:
    data = path.read_bytes()
    if data[:5].lower() == b"solid" and b"facet" in data[:1024]:
        numbers = re.findall(rb"vertex\s+(\S+)\s+(\S+)\s+(\S+)", data)
        return np.array(numbers, dtype=np.float64).reshape(-1, 3)
    count = int(np.frombuffer(data, dtype="<u4", count=1, offset=80)[0]) if len(data) >= 84 else 0
    records = np.frombuffer(
        data, dtype=[("normal", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")], count=count, offset=84
    )
    return records["v"].reshape(-1, 3).astype(np.float64)


def _ply_vertices(path: Path) -> np.ndarray:
    data = path.read_bytes()
    end = data.find(b"end_header")
    if end < 0:
        raise ValueError(f"{path}: not a PLY file (no end_header)")
    header = data[:end].decode("ascii", errors="replace").splitlines()
    body_start = data.index(b"\n", end) + 1
    file_format = next((line.split()[1] for line in header if line.startswith("format")), "ascii")
    properties: list[tuple[str, str]] = []
    vertex_count, in_vertex, vertex_is_first = 0, False, None
    for line in header:
        words = line.split()
        if words[:1] == ["element"]:
            in_vertex = words[1] == "vertex"
            vertex_is_first = in_vertex if vertex_is_first is None else vertex_is_first
            vertex_count = int(words[2]) if in_vertex else vertex_count
        elif words[:1] == ["property"] and in_vertex:
            if words[1] == "list":
                raise ValueError(f"{path}: list properties on vertices are not supported")
            properties.append((words[2], _PLY_TYPES[words[1]]))
    names = [name for name, _ in properties]
    if not vertex_count or not {"x", "y", "z"} <= set(names) or not vertex_is_first:
        return np.zeros((0, 3))
    if file_format == "ascii":
        lines = data[body_start:].decode("ascii", errors="replace").splitlines()[:vertex_count]
        table = np.array([line.split()[: len(names)] for line in lines], dtype=np.float64)
        return table[:, [names.index(axis) for axis in "xyz"]]
    order = "<" if file_format == "binary_little_endian" else ">"
    dtype = np.dtype([(name, order + code) for name, code in properties])
    records = np.frombuffer(data, dtype=dtype, count=vertex_count, offset=body_start)
    return np.stack([records[axis].astype(np.float64) for axis in "xyz"], axis=-1)


def missing_obj_textures(path: str | Path) -> list[str]:
    """Material libraries and texture maps an OBJ refers to that do not exist on disk."""
    path = Path(path)
    missing = []
    for line in path.read_text(errors="replace").splitlines():
        if not line.startswith("mtllib"):
            continue
        for name in line.split(maxsplit=1)[1:]:
            library = path.parent / name.strip()
            if not library.is_file():
                missing.append(str(library))
                continue
            for entry in library.read_text(errors="replace").splitlines():
                words = entry.strip().split(maxsplit=1)
                if len(words) == 2 and (words[0].startswith("map_") or words[0] in ("bump", "disp", "decal", "norm")):
                    try:
                        texture = shlex.split(words[1])[-1]  # options such as -s 1 1 1 come first
                    except ValueError:
                        texture = words[1].split()[-1]
                    if not (library.parent / texture).is_file():
                        missing.append(texture)
    return missing
