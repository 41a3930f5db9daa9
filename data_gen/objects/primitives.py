"""Closed triangle-mesh primitives in numpy, faces wound counter-clockwise seen from outside.

Each function returns ``(vertices, faces)``: (V, 3) float64 and (F, 3) int64. Frame: Z up.
"""

from __future__ import annotations

import numpy as np

from pun_lightning.geometry import minimal_rotation

Mesh = tuple[np.ndarray, np.ndarray]

_BOX_FACES = np.array(
    [[0, 2, 3], [0, 3, 1], [4, 5, 7], [4, 7, 6], [0, 1, 5], [0, 5, 4],
     [2, 6, 7], [2, 7, 3], [0, 4, 6], [0, 6, 2], [1, 3, 7], [1, 7, 5]]
)  # fmt: skip


def box(center: tuple[float, float, float], size: tuple[float, float, float]) -> Mesh:
    """An axis-aligned box; vertex ``i`` has corner bits ``(i & 1, i >> 1 & 1, i >> 2 & 1)``."""
    bits = np.array([[i & 1, (i >> 1) & 1, (i >> 2) & 1] for i in range(8)], dtype=np.float64)
    vertices = np.asarray(center, np.float64) + (bits - 0.5) * np.asarray(size, np.float64)
    return vertices, _BOX_FACES.copy()


def frustum(radius_bottom: float, radius_top: float, height: float, segments: int = 16, z_bottom: float = 0.0) -> Mesh:
    """A capped (truncated) cone along +Z from ``z_bottom``; equal radii give a cylinder."""
    angles = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    ring = np.stack([np.cos(angles), np.sin(angles)], axis=-1)
    bottom = np.column_stack([radius_bottom * ring, np.full(segments, z_bottom)])
    top = np.column_stack([radius_top * ring, np.full(segments, z_bottom + height)])
    centers = np.array([[0.0, 0.0, z_bottom], [0.0, 0.0, z_bottom + height]])
    vertices = np.concatenate([bottom, top, centers])
    i = np.arange(segments)
    j = (i + 1) % segments
    sides = np.concatenate([np.stack([i, j, segments + j], 1), np.stack([i, segments + j, segments + i], 1)])
    bottom_cap = np.stack([np.full(segments, 2 * segments), j, i], 1)
    top_cap = np.stack([np.full(segments, 2 * segments + 1), segments + i, segments + j], 1)
    return vertices, np.concatenate([sides, bottom_cap, top_cap])


def ellipsoid(
    center: tuple[float, float, float], radii: tuple[float, float, float], segments: int = 16, rings: int = 8
) -> Mesh:
    """A UV ellipsoid (poles on the Z axis)."""
    theta = np.linspace(0.0, np.pi, rings + 1)[1:-1]
    phi = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    body = np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], -1).reshape(-1, 3)
    unit = np.concatenate([body, [[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]]])
    north, south = len(body), len(body) + 1
    faces = []
    j = (np.arange(segments) + 1) % segments
    i = np.arange(segments)
    faces.append(np.stack([np.full(segments, north), i, j], 1))
    for ring in range(rings - 2):
        a, b = ring * segments + i, ring * segments + j
        c, d = a + segments, b + segments
        faces += [np.stack([a, c, d], 1), np.stack([a, d, b], 1)]
    last = (rings - 2) * segments
    faces.append(np.stack([np.full(segments, south), last + j, last + i], 1))
    return np.asarray(center, np.float64) + unit * np.asarray(radii, np.float64), np.concatenate(faces)


def torus(
    major_radius: float, minor_radius: float, segments: int = 20, tube_segments: int = 8, arc_rad: float = 2 * np.pi
) -> Mesh:
    """A torus about +Z through the origin; ``arc_rad < 2π`` gives an open (capped) arc, e.g. a handle."""
    closed = arc_rad >= 2.0 * np.pi - 1e-9
    count = segments if closed else segments + 1
    u = np.linspace(0.0, arc_rad, count, endpoint=not closed)
    v = np.linspace(0.0, 2.0 * np.pi, tube_segments, endpoint=False)
    uu, vv = np.meshgrid(u, v, indexing="ij")
    radial = major_radius + minor_radius * np.cos(vv)
    vertices = np.stack([radial * np.cos(uu), radial * np.sin(uu), minor_radius * np.sin(vv)], -1).reshape(-1, 3)
    faces = []
    k = np.arange(tube_segments)
    k_next = (k + 1) % tube_segments
    for ring in range(segments if closed else count - 1):
        nxt = (ring + 1) % count
        a, b = ring * tube_segments + k, ring * tube_segments + k_next
        c, d = nxt * tube_segments + k, nxt * tube_segments + k_next
        faces += [np.stack([a, c, d], 1), np.stack([a, d, b], 1)]
    if not closed:  # cap both ends with fans around their centres
        centers = np.array(
            [[major_radius, 0.0, 0.0], [major_radius * np.cos(arc_rad), major_radius * np.sin(arc_rad), 0.0]]
        )
        start, end = len(vertices), len(vertices) + 1
        vertices = np.concatenate([vertices, centers])
        last = (count - 1) * tube_segments
        faces += [np.stack([np.full(tube_segments, start), k_next, k], 1)]
        faces += [np.stack([np.full(tube_segments, end), last + k, last + k_next], 1)]
    return vertices, np.concatenate(faces)


def place(mesh: Mesh, rotation: np.ndarray | None = None, translation=(0.0, 0.0, 0.0)) -> Mesh:
    """Rotate (3×3) then translate a mesh."""
    vertices, faces = mesh
    if rotation is not None:
        vertices = vertices @ np.asarray(rotation).T
    return vertices + np.asarray(translation, np.float64), faces


def rotation_z(angle_rad: float) -> np.ndarray:
    """(3, 3) rotation about +Z."""
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rotation_x(angle_rad: float) -> np.ndarray:
    """(3, 3) rotation about +X."""
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rod(start, end, radius: float, segments: int = 12, radius_end: float | None = None) -> Mesh:
    """A capped cylinder (or frustum) from point ``start`` to point ``end``."""
    start, end = np.asarray(start, np.float64), np.asarray(end, np.float64)
    length = float(np.linalg.norm(end - start))
    mesh = frustum(radius, radius if radius_end is None else radius_end, length, segments)
    return place(mesh, minimal_rotation(np.array([0.0, 0.0, 1.0]), end - start), start)


def lathe(profile_rz: np.ndarray, segments: int = 24) -> Mesh:
    """A surface of revolution about +Z.

    Args:
        profile_rz: (P, 2) points ``(radius, z)``, traversed with the solid on the left (for a cup:
            out along the bottom, up the outside, in over the lip, down the inside). Points with radius
            0 close the surface on the axis.
        segments: points per ring.
    """
    profile = np.asarray(profile_rz, np.float64)
    angles = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    ring = np.stack([np.cos(angles), np.sin(angles)], -1)
    vertices = np.concatenate([np.column_stack([r * ring, np.full(segments, z)]) for r, z in profile])
    i = np.arange(segments)
    j = (i + 1) % segments
    faces = []
    for k in range(len(profile) - 1):
        a, b = k * segments + i, k * segments + j
        c, d = a + segments, b + segments
        faces += [np.stack([a, b, d], 1), np.stack([a, d, c], 1)]
    return vertices, np.concatenate(faces)
