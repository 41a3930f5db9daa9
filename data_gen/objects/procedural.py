"""Procedural ShapeNet-like objects: the built-in default object source (ShapeNet can't be fetched here).

Each category is a parametric generator of closed primitives (boxes, rods, lathed profiles, tori)
with real variety within the category: proportions, part counts, optional parts, symmetric and
asymmetric variants, and per-instance materials (base colours, a few procedural textures, some
gloss). Categories differ in occlusion structure (cavities of mugs and cabinets, thin legs of chairs
and tables, handles, overhangs), which is what uncertainty maps measure.

An instance is a pure function of ``(category, instance index, seed)``. Objects are built Z up,
facing −Y (the "front" seen from a camera at φ = 270°), and normalised (bounding-box diagonal 1).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from data_gen.objects import primitives as P
from data_gen.objects.mesh import TEXTURES, Material, ObjectMesh, PartMesh
from pun_lightning.seeding import name_key


class _Builder:
    """Collects primitive meshes, each tagged with a material slot."""

    def __init__(self, rng: np.random.Generator, materials: list[Material]):
        self.rng = rng
        self.materials = materials
        self.parts: list[PartMesh] = []

    def add(self, mesh: P.Mesh, slot: int = 0) -> None:
        vertices, faces = mesh
        self.parts.append(PartMesh(np.asarray(vertices, np.float64), np.asarray(faces, np.int64), slot))

    def box(self, center, size, slot: int = 0) -> None:
        self.add(P.box(center, size), slot)

    def rod(self, start, end, radius, slot: int = 0, segments: int = 12) -> None:
        self.add(P.rod(start, end, radius, segments), slot)

    def uniform(self, low: float, high: float) -> float:
        return float(self.rng.uniform(low, high))

    def chance(self, probability: float) -> bool:
        return bool(self.rng.random() < probability)

    def integer(self, low: int, high: int) -> int:
        """Uniform integer in [low, high]."""
        return int(self.rng.integers(low, high + 1))


# Palettes per category family (linear RGB); each instance jitters one of them.
_PALETTES = {
    "wood": [(0.35, 0.18, 0.07), (0.55, 0.32, 0.14), (0.22, 0.11, 0.05), (0.65, 0.45, 0.25)],
    "metal": [(0.6, 0.6, 0.62), (0.3, 0.3, 0.32), (0.75, 0.7, 0.55), (0.1, 0.1, 0.12)],
    "paint": [
        (0.7, 0.05, 0.04),
        (0.05, 0.15, 0.6),
        (0.85, 0.85, 0.82),
        (0.05, 0.4, 0.1),
        (0.9, 0.6, 0.05),
        (0.08, 0.08, 0.08),
    ],
    "fabric": [(0.3, 0.35, 0.5), (0.6, 0.2, 0.15), (0.5, 0.5, 0.45), (0.15, 0.3, 0.2), (0.7, 0.6, 0.4)],
    "plastic": [(0.05, 0.05, 0.05), (0.8, 0.8, 0.8), (0.1, 0.3, 0.7), (0.7, 0.1, 0.3)],
    "ceramic": [(0.9, 0.9, 0.85), (0.2, 0.4, 0.6), (0.7, 0.3, 0.2), (0.3, 0.5, 0.3)],
    "glass": [(0.1, 0.4, 0.15), (0.35, 0.2, 0.05), (0.6, 0.75, 0.8)],
}
_FAMILY_FINISH = {  # (roughness range, metallic)
    "wood": ((0.5, 0.9), 0.0), "metal": ((0.15, 0.45), 1.0), "paint": ((0.15, 0.5), 0.0),
    "fabric": ((0.8, 1.0), 0.0), "plastic": ((0.2, 0.6), 0.0), "ceramic": ((0.05, 0.3), 0.0),
    "glass": ((0.05, 0.2), 0.0),
}  # fmt: skip


def _material(rng: np.random.Generator, family: str, texture_probability: float = 0.3) -> Material:
    palette = _PALETTES[family]
    base = np.clip(np.asarray(palette[rng.integers(len(palette))]) * rng.uniform(0.8, 1.2, 3), 0.0, 1.0)
    (rough_low, rough_high), metallic = _FAMILY_FINISH[family]
    texture = None
    if rng.random() < texture_probability:
        texture = "wave" if family == "wood" else str(rng.choice(TEXTURES))
    second = np.clip(base * rng.uniform(0.3, 0.7), 0.0, 1.0) if rng.random() < 0.7 else rng.uniform(0.0, 1.0, 3)
    return Material(
        base_color=tuple(float(c) for c in base),
        roughness=float(rng.uniform(rough_low, rough_high)),
        metallic=metallic,
        texture=texture,
        texture_scale=float(rng.uniform(3.0, 12.0)),
        texture_color=tuple(float(c) for c in second),
    )


def _lift(b: _Builder, height: float) -> None:
    """Raise every part built so far (to stand it on legs added next)."""
    for part in b.parts:
        part.vertices[:, 2] += height


def _legs(
    b: _Builder, half_x: float, half_y: float, top_z: float, radius: float, splay: float, slot: int, square: bool
):
    for sx in (-1, 1):
        for sy in (-1, 1):
            top = (sx * half_x, sy * half_y, top_z)
            foot = (sx * (half_x + splay), sy * (half_y + splay), 0.0)
            if square:
                b.box(
                    ((top[0] + foot[0]) / 2, (top[1] + foot[1]) / 2, top_z / 2), (2 * radius, 2 * radius, top_z), slot
                )
            else:
                b.rod(foot, top, radius, slot)


def _chair(b: _Builder) -> None:
    width, depth, seat_z = b.uniform(0.4, 0.6), b.uniform(0.4, 0.6), b.uniform(0.4, 0.55)
    thick = b.uniform(0.03, 0.08)
    b.box((0, 0, seat_z), (width, depth, thick), 1 if b.chance(0.5) else 0)
    _legs(b, width / 2 - 0.03, depth / 2 - 0.03, seat_z, b.uniform(0.012, 0.03), b.uniform(0.0, 0.05), 0, b.chance(0.5))
    back_h = b.uniform(0.35, 0.6)
    back_y = depth / 2 - 0.02
    if b.chance(0.5):  # solid back, possibly reclined
        tilt = b.uniform(0.0, 0.3)
        mesh = P.box((0, 0, back_h / 2), (width, 0.04, back_h))
        b.add(P.place(mesh, P.rotation_x(-tilt), (0, back_y, seat_z)), 1)
    else:  # two posts and slats
        for sx in (-1, 1):
            b.rod((sx * (width / 2 - 0.03), back_y, seat_z), (sx * (width / 2 - 0.03), back_y, seat_z + back_h), 0.02)
        for k in range(b.integer(1, 4)):
            z = seat_z + back_h * (0.35 + 0.6 * (k + 1) / 5)
            b.box((0, back_y, z), (width - 0.04, 0.025, 0.05), 0)
    if b.chance(0.35):  # arms
        arm_z = seat_z + b.uniform(0.15, 0.25)
        for sx in (-1, 1):
            x = sx * (width / 2 + 0.02)
            b.box((x, 0, arm_z), (0.05, depth, 0.04), 0)
            b.rod((x, -depth / 2 + 0.05, seat_z), (x, -depth / 2 + 0.05, arm_z), 0.015)


def _table(b: _Builder) -> None:
    width, depth, height = b.uniform(0.8, 1.6), b.uniform(0.5, 1.0), b.uniform(0.45, 0.8)
    round_top = b.chance(0.3)
    thick = b.uniform(0.03, 0.07)
    if round_top:
        radius = depth * 0.6
        b.add(P.frustum(radius, radius, thick, 32, height - thick), 1)
        b.rod((0, 0, 0.02), (0, 0, height - thick), b.uniform(0.03, 0.07))
        b.add(P.frustum(radius * 0.5, radius * 0.4, 0.04, 24, 0.0), 0)
    else:
        b.box((0, 0, height - thick / 2), (width, depth, thick), 1)
        _legs(b, width / 2 - 0.06, depth / 2 - 0.06, height - thick, b.uniform(0.02, 0.045), 0.0, 0, b.chance(0.6))
        if b.chance(0.4):  # lower shelf
            b.box((0, 0, height * 0.25), (width - 0.1, depth - 0.1, 0.025), 1)


def _bench(b: _Builder) -> None:
    length, depth, seat_z = b.uniform(1.0, 1.8), b.uniform(0.3, 0.5), b.uniform(0.35, 0.5)
    slats = b.integer(1, 4)
    for k in range(slats):
        y = -depth / 2 + depth * (k + 0.5) / slats
        b.box((0, y, seat_z), (length, depth / slats * 0.85, 0.04), 1)
    if b.chance(0.5):  # side panels
        for sx in (-1, 1):
            b.box((sx * (length / 2 - 0.05), 0, seat_z / 2), (0.05, depth, seat_z), 0)
    else:
        _legs(b, length / 2 - 0.08, depth / 2 - 0.05, seat_z, 0.025, 0.03, 0, True)
    if b.chance(0.6):  # backrest
        back = b.uniform(0.25, 0.45)
        for sx in (-1, 1):
            b.rod(
                (sx * (length / 2 - 0.08), depth / 2, seat_z),
                (sx * (length / 2 - 0.08), depth / 2 + 0.05, seat_z + back),
                0.02,
            )
        for k in range(b.integer(1, 3)):
            b.box((0, depth / 2 + 0.04, seat_z + back * (0.5 + 0.25 * k)), (length - 0.1, 0.025, 0.07), 1)


def _cabinet(b: _Builder) -> None:
    width, depth, height = b.uniform(0.5, 1.0), b.uniform(0.35, 0.6), b.uniform(0.6, 1.6)
    wall = 0.03
    open_front = b.chance(0.4)
    # Carcass: back, sides, top, bottom; an open front leaves a cavity with shelves.
    b.box((0, depth / 2 - wall / 2, height / 2), (width, wall, height), 0)
    for sx in (-1, 1):
        b.box((sx * (width / 2 - wall / 2), 0, height / 2), (wall, depth, height), 0)
    for z in (wall / 2, height - wall / 2):
        b.box((0, 0, z), (width, depth, wall), 0)
    shelves = b.integer(1, 4)
    for k in range(shelves):
        b.box((0, 0, height * (k + 1) / (shelves + 1)), (width - 2 * wall, depth - wall, 0.02), 0)
    if not open_front:
        doors = b.integer(1, 2)
        door_w = width / doors
        for k in range(doors):
            x = -width / 2 + door_w * (k + 0.5)
            b.box((x, -depth / 2 - 0.01, height / 2), (door_w - 0.01, 0.02, height - 0.01), 1)
            knob_x = x + (door_w / 2 - 0.05) * (1 if k == 0 and doors == 2 else -1)
            b.box((knob_x, -depth / 2 - 0.04, height / 2), (0.02, 0.04, 0.12), 2)
    if b.chance(0.5):  # feet
        _lift(b, 0.06)
        _legs(b, width / 2 - 0.04, depth / 2 - 0.04, 0.06, 0.02, 0.0, 2, True)


def _car(b: _Builder) -> None:
    length, width, height = b.uniform(0.9, 1.3), b.uniform(0.4, 0.55), b.uniform(0.18, 0.3)
    wheel_r = b.uniform(0.09, 0.13)
    clearance = wheel_r * 0.8
    b.box((0, 0, clearance + height / 2), (width, length, height), 0)
    cabin_len = length * b.uniform(0.35, 0.6)
    cabin_offset = length * b.uniform(-0.15, 0.1)
    cabin = P.frustum(1.0, b.uniform(0.6, 0.9), 1.0, 4)  # a tapered four-sided cabin
    vertices, faces = P.place(cabin, P.rotation_z(np.pi / 4))
    vertices = vertices * np.array([width * 0.65, cabin_len * 0.7, height * b.uniform(0.7, 1.1)])
    b.add((vertices + np.array([0, cabin_offset, clearance + height]), faces), 1)
    for sy in (-1, 1):
        for sx in (-1, 1):
            y = sy * length * 0.33
            b.add(
                P.rod((sx * width / 2 - 0.02 * sx, y, wheel_r), (sx * (width / 2 + 0.05), y, wheel_r), wheel_r, 16), 2
            )
    if b.chance(0.3):  # rear spoiler
        b.box((0, length / 2 - 0.05, clearance + height + 0.07), (width * 0.9, 0.06, 0.015), 1)
        for sx in (-1, 1):
            b.box((sx * width * 0.3, length / 2 - 0.05, clearance + height + 0.035), (0.02, 0.03, 0.07), 1)


def _airplane(b: _Builder) -> None:
    length, radius = b.uniform(1.0, 1.6), b.uniform(0.06, 0.1)
    b.add(P.ellipsoid((0, 0, 0), (radius, length / 2, radius), 16, 10), 0)
    span, chord, sweep = b.uniform(0.9, 1.6), b.uniform(0.15, 0.3), b.uniform(0.0, 0.5)
    wing_z = b.uniform(-0.6, 0.6) * radius
    for sx in (-1, 1):
        wing = P.box((sx * span / 4, 0, 0), (span / 2, chord, 0.02))
        shear = np.array([[1, 0, 0], [sx * sweep, 1, 0], [0, 0, 1]], dtype=np.float64)
        vertices, faces = wing
        b.add((vertices @ shear.T + np.array([0, b.uniform(-0.05, 0.05), wing_z]), faces), 1)
    b.box((0, length * 0.42, radius + 0.08), (0.02, chord * 0.8, 0.18), 1)  # fin
    tail_span = span * b.uniform(0.25, 0.4)
    b.box((0, length * 0.43, radius * 0.3), (tail_span, chord * 0.5, 0.015), 1)
    engines = b.integer(0, 2)
    for k in range(engines):
        x = span * (0.15 + 0.12 * k)
        for sx in (-1, 1):
            b.add(P.rod((sx * x, -chord, wing_z - 0.06), (sx * x, chord * 0.6, wing_z - 0.06), 0.04, 12), 2)


def _watercraft(b: _Builder) -> None:
    length, beam, depth = b.uniform(1.0, 1.6), b.uniform(0.25, 0.45), b.uniform(0.12, 0.25)
    hull = P.ellipsoid((0, 0, 0), (beam / 2, length / 2, depth), 16, 10)
    vertices, faces = hull
    vertices = vertices.copy()
    vertices[:, 2] = np.minimum(vertices[:, 2], depth * 0.3)  # flatten the deck
    b.add((vertices, faces), 0)
    if b.chance(0.5):  # sailboat
        mast_h = b.uniform(0.6, 1.1)
        mast_y = b.uniform(-0.15, 0.05) * length
        b.rod((0, mast_y, 0), (0, mast_y, mast_h), 0.012, 1)
        sail = np.array([[0, mast_y, 0.1], [0, mast_y + length * 0.35, 0.1], [0, mast_y, mast_h * 0.95]])
        b.add(
            (
                np.concatenate([sail, sail + np.array([0.005, 0.0, 0.0])]),
                np.array([[0, 1, 2], [3, 5, 4], [0, 3, 4], [0, 4, 1], [1, 4, 5], [1, 5, 2], [2, 5, 3], [2, 3, 0]]),
            ),
            2,
        )
    else:  # motor boat with a cabin
        cabin_len = length * b.uniform(0.2, 0.4)
        b.box((0, b.uniform(-0.1, 0.15) * length, depth * 0.3 + 0.07), (beam * 0.6, cabin_len, 0.14), 1)
        if b.chance(0.5):
            b.rod((0, length * 0.1, depth * 0.3 + 0.14), (0, length * 0.1, depth * 0.3 + 0.35), 0.01, 2)


def _lamp(b: _Builder) -> None:
    base_r = b.uniform(0.1, 0.2)
    b.add(P.frustum(base_r, base_r * 0.8, 0.04, 24), 0)
    height = b.uniform(0.5, 1.2)
    if b.chance(0.5):  # straight pole, conical shade
        b.rod((0, 0, 0.04), (0, 0, height), 0.015, 0)
        shade_r = b.uniform(0.12, 0.25)
        profile = [
            (shade_r, height - 0.1),
            (shade_r * 0.5, height + 0.1),
            (shade_r * 0.47, height + 0.09),
            (shade_r * 0.97, height - 0.1),
        ]
        b.add(P.lathe(np.array([*profile, profile[0]]), 28), 1)
    else:  # articulated desk lamp, asymmetric
        elbow = np.array([b.uniform(0.1, 0.3), 0, height * 0.6])
        head = elbow + np.array([b.uniform(0.1, 0.3), 0, b.uniform(-0.1, 0.2)])
        b.rod((0, 0, 0.04), elbow, 0.012, 0)
        b.rod(elbow, head, 0.012, 0)
        b.add(P.ellipsoid(tuple(elbow), (0.025, 0.025, 0.025), 8, 6), 0)
        shade = P.lathe(
            np.array([(0.0, 0.0), (0.04, 0.0), (0.09, -0.1), (0.085, -0.1), (0.035, -0.005), (0.0, -0.005)]), 20
        )
        b.add(P.place(shade, None, head), 1)


def _display(b: _Builder) -> None:
    width, aspect = b.uniform(0.6, 1.0), b.uniform(0.5, 0.75)
    height = width * aspect
    stand_h = b.uniform(0.1, 0.25)
    thick = b.uniform(0.02, 0.06)
    b.box((0, 0, stand_h + height / 2), (width, thick, height), 0)
    b.box((0, -thick / 2 - 0.001, stand_h + height / 2), (width * 0.94, 0.002, height * 0.9), 1)  # screen
    if b.chance(0.5):
        b.box((0, thick, stand_h / 2 + 0.05), (0.06, 0.03, stand_h + 0.1), 0)
        b.box((0, thick, 0.01), (width * 0.4, 0.2, 0.02), 0)
    else:
        b.rod((0, thick, 0.0), (0, thick, stand_h + 0.05), 0.02, 0)
        b.add(P.frustum(0.12, 0.11, 0.02, 24), 0)


def _loudspeaker(b: _Builder) -> None:
    width, depth, height = b.uniform(0.2, 0.4), b.uniform(0.2, 0.35), b.uniform(0.35, 1.0)
    b.box((0, 0, height / 2), (width, depth, height), 0)
    drivers = b.integer(1, 3)
    for k in range(drivers):
        z = height * (k + 0.5) / drivers
        radius = min(width, height / drivers) * b.uniform(0.25, 0.4)
        cone = P.lathe(np.array([(radius, 0.0), (radius, 0.015), (radius * 0.3, -0.02), (0.0, -0.02)]), 24)
        b.add(P.place(cone, P.rotation_x(np.pi / 2), (0, -depth / 2 - 0.001, z)), 1)
    if b.chance(0.4):  # on a stand
        _lift(b, 0.3)
        b.rod((0, 0, 0.02), (0, 0, 0.3), 0.02, 2)
        b.add(P.frustum(0.12, 0.12, 0.02, 16), 2)


def _rifle(b: _Builder) -> None:
    length = b.uniform(1.0, 1.4)
    barrel_len = length * b.uniform(0.4, 0.55)
    b.box((0, 0, 0), (0.05, length * 0.3, 0.08), 0)  # receiver
    b.rod((0, -length * 0.15, 0.01), (0, -length * 0.15 - barrel_len, 0.01), b.uniform(0.01, 0.018), 0)
    stock = P.box((0, 0, 0), (0.045, length * 0.3, 0.1))
    b.add(P.place(stock, P.rotation_x(b.uniform(0.05, 0.2)), (0, length * 0.3, -0.03)), 1)
    b.box((0, -length * 0.05, -0.09), (0.03, 0.05, b.uniform(0.08, 0.2)), 0)  # magazine
    b.box((0, length * 0.08, -0.07), (0.03, 0.04, 0.08), 1)  # grip
    if b.chance(0.5):  # scope
        b.rod((0, length * 0.1, 0.08), (0, -length * 0.1, 0.08), 0.025, 2)
    if b.chance(0.4):  # foregrip
        b.box((0, -length * 0.22, -0.02), (0.04, length * 0.15, 0.04), 1)


def _sofa(b: _Builder) -> None:
    width, depth, seat_z = b.uniform(1.2, 2.0), b.uniform(0.6, 0.9), b.uniform(0.3, 0.45)
    b.box((0, 0, seat_z / 2), (width, depth, seat_z), 0)
    back_h = b.uniform(0.3, 0.5)
    b.box((0, depth / 2 - 0.1, seat_z + back_h / 2), (width, 0.2, back_h), 0)
    arms = b.integer(0, 2)  # 1 arm: an asymmetric chaise
    arm_h = b.uniform(0.1, 0.25)
    for sx in [(-1,), (-1, 1)][arms - 1] if arms else ():
        b.box((sx * (width / 2 - 0.08), 0, seat_z + arm_h / 2), (0.16, depth, arm_h), 0)
    cushions = b.integer(1, 3)
    usable = width - 0.32
    for k in range(cushions):
        x = -usable / 2 + usable * (k + 0.5) / cushions
        b.box((x, -0.05, seat_z + 0.05), (usable / cushions - 0.02, depth - 0.25, 0.1), 1)
    if b.chance(0.7):
        leg_h = b.uniform(0.04, 0.15)
        _lift(b, leg_h)
        _legs(b, width / 2 - 0.08, depth / 2 - 0.08, leg_h, 0.02, 0.0, 2, False)


def _bed(b: _Builder) -> None:
    width, length = b.uniform(0.9, 1.6), b.uniform(1.7, 2.1)
    frame_z = b.uniform(0.2, 0.35)
    b.box((0, 0, frame_z / 2 + 0.05), (width, length, frame_z - 0.05), 0)
    b.box((0, 0, frame_z + 0.1), (width - 0.05, length - 0.08, 0.2), 1)  # mattress
    head_h = b.uniform(0.5, 1.0)
    b.box((0, length / 2, head_h / 2), (width + 0.05, 0.06, head_h), 0)
    if b.chance(0.5):
        b.box((0, -length / 2, frame_z / 2 + 0.1), (width + 0.05, 0.05, frame_z + 0.2), 0)
    pillows = b.integer(1, 2)
    for k in range(pillows):
        x = 0 if pillows == 1 else (k - 0.5) * width * 0.5
        b.add(P.ellipsoid((x, length / 2 - 0.25, frame_z + 0.25), (width * 0.2 / pillows + 0.1, 0.15, 0.06), 12, 6), 2)
    _legs(b, width / 2 - 0.05, length / 2 - 0.05, 0.05, 0.03, 0.0, 0, True)


def _telephone(b: _Builder) -> None:
    if b.chance(0.6):  # handheld: a slab with a screen, sometimes a camera bump
        width, height, thick = b.uniform(0.3, 0.45), b.uniform(0.6, 0.9), b.uniform(0.04, 0.08)
        b.box((0, 0, height / 2), (width, thick, height), 0)
        b.box((0, -thick / 2 - 0.002, height / 2), (width * 0.9, 0.004, height * 0.88), 1)
        if b.chance(0.6):
            b.add(
                P.rod(
                    (width * 0.25, thick / 2, height * 0.85), (width * 0.25, thick / 2 + 0.015, height * 0.85), 0.04, 16
                ),
                2,
            )
    else:  # desk phone: base with a keypad and a handset
        width, depth = b.uniform(0.6, 0.8), b.uniform(0.5, 0.7)
        b.box((0, 0, 0.06), (width, depth, 0.12), 0)
        for row in range(4):
            for col in range(3):
                b.box((-0.1 + 0.1 * col, -depth / 2 + 0.1 + 0.07 * row, 0.13), (0.06, 0.05, 0.02), 1)
        handset_len = width * 0.9
        b.box((0, depth * 0.25, 0.17), (handset_len * 0.7, 0.08, 0.05), 2)
        for sx in (-1, 1):
            b.box((sx * handset_len * 0.4, depth * 0.25, 0.14), (0.12, 0.12, 0.08), 2)


def _mug(b: _Builder) -> None:
    radius, height, wall = b.uniform(0.3, 0.45), b.uniform(0.6, 1.0), b.uniform(0.02, 0.05)
    taper = b.uniform(0.8, 1.1)
    profile = [(0.0, 0.0), (radius * taper, 0.0), (radius, height), (radius - wall, height),
               (radius * taper - wall, wall), (0.0, wall)]  # fmt: skip
    b.add(P.lathe(np.array(profile), 32), 0)
    if b.chance(0.85):  # handle on +X (or, rarely, two)
        handle = P.torus(height * 0.25, b.uniform(0.025, 0.05), 16, 8, arc_rad=np.pi)
        rotation = P.rotation_x(np.pi / 2) @ P.rotation_z(-np.pi / 2)
        b.add(P.place(handle, rotation, (radius * 0.97, 0, height * 0.5)), 1)
        if b.chance(0.15):
            b.add(P.place(handle, P.rotation_z(np.pi) @ rotation, (-radius * 0.97, 0, height * 0.5)), 1)


def _bottle(b: _Builder) -> None:
    radius, body_h = b.uniform(0.15, 0.3), b.uniform(0.5, 0.9)
    neck_r, neck_h = radius * b.uniform(0.25, 0.45), b.uniform(0.15, 0.35)
    shoulder = b.uniform(0.08, 0.25)
    top = body_h + shoulder + neck_h
    profile = [(0.0, 0.0), (radius, 0.0), (radius, body_h), (neck_r, body_h + shoulder), (neck_r, top),
               (neck_r * 0.8, top), (neck_r * 0.8, body_h), (0.0, body_h)]  # fmt: skip
    b.add(P.lathe(np.array(profile), 28), 0)
    if b.chance(0.7):  # cap
        b.add(P.frustum(neck_r * 1.1, neck_r * 1.1, b.uniform(0.03, 0.08), 20, top), 1)
    if b.chance(0.5):  # label band
        b.add(P.frustum(radius * 1.01, radius * 1.01, body_h * 0.4, 28, body_h * 0.3), 2)


_GENERATORS: dict[str, tuple[Callable[[_Builder], None], tuple[str, str, str]]] = {
    # category: (generator, material families for slots 0, 1, 2)
    "airplane": (_airplane, ("paint", "metal", "metal")),
    "bench": (_bench, ("metal", "wood", "metal")),
    "cabinet": (_cabinet, ("wood", "wood", "metal")),
    "car": (_car, ("paint", "glass", "plastic")),
    "chair": (_chair, ("wood", "fabric", "metal")),
    "display": (_display, ("plastic", "plastic", "metal")),
    "lamp": (_lamp, ("metal", "fabric", "metal")),
    "loudspeaker": (_loudspeaker, ("wood", "plastic", "metal")),
    "rifle": (_rifle, ("metal", "wood", "metal")),
    "sofa": (_sofa, ("fabric", "fabric", "wood")),
    "table": (_table, ("wood", "wood", "metal")),
    "telephone": (_telephone, ("plastic", "glass", "metal")),
    "watercraft": (_watercraft, ("paint", "wood", "fabric")),
    "mug": (_mug, ("ceramic", "ceramic", "ceramic")),
    "bottle": (_bottle, ("glass", "plastic", "paint")),
    "bed": (_bed, ("wood", "fabric", "fabric")),
}

#: The procedural categories, in a fixed order.
CATEGORIES: tuple[str, ...] = tuple(_GENERATORS)


def _rng(category: str, index: int, seed: int) -> np.random.Generator:
    return np.random.default_rng([seed, name_key(category), index])


def make_object(category: str, index: int, seed: int = 0) -> ObjectMesh:
    """The procedural instance ``index`` of ``category``, normalised; deterministic in its arguments.

    Raises:
        ValueError: for an unknown category (the message lists the known ones) or a negative index.
    """
    if category not in _GENERATORS:
        raise ValueError(f"unknown procedural category {category!r}; known: {', '.join(CATEGORIES)}")
    if index < 0:
        raise ValueError(f"instance index must be non-negative, got {index}")
    generator, families = _GENERATORS[category]
    rng = _rng(category, index, seed)
    materials = [_material(rng, family) for family in families]
    builder = _Builder(rng, materials)
    generator(builder)
    mirrored = rng.random() < 0.5  # mirror image about the YZ plane: same category, other handedness
    parts = builder.parts
    if mirrored:
        parts = [
            PartMesh(part.vertices * np.array([-1.0, 1.0, 1.0]), part.faces[:, ::-1].copy(), part.material_index)
            for part in parts
        ]
    yaw = rng.uniform(-0.25, 0.25)  # a little pose variety (radians), as in ShapeNet alignments
    parts = [PartMesh(part.vertices @ P.rotation_z(yaw).T, part.faces, part.material_index) for part in parts]
    return ObjectMesh(tuple(parts), tuple(materials)).normalized()
