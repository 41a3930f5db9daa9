"""Rendering speed: ``BlenderRenderer.render`` against a bare ``bpy.ops.render.render`` loop.

    python benchmarks/render.py [--frames 40] [--category chair]

For each resolution (64/128/256 px) and sample count (4/16) this prints frames per second of the
renderer (which also writes and reads back the multilayer EXR and converts it to arrays) and of a bare
render loop over the same scene, settings and poses, measured in the same process, and their ratio
(target: within 1.3×). It ends with objects per hour for the NUM protocol: 48 input views plus the
48 anchors of each (48 × 48 frames) per object, at 64 px.
"""

from __future__ import annotations

import argparse
import time

import bpy
import numpy as np
from mathutils import Matrix

from data_gen.objects.sources import procedural_objects
from data_gen.render import BlenderRenderer, RenderSettings
from pun_lightning.geometry import DEFAULT_RADIUS_M, canonical_anchors, look_at_directions, view_anchors


def _bare_loop(renderer: BlenderRenderer, poses: np.ndarray) -> float:
    """Seconds per frame of camera moves plus ``render.render()`` with nothing written."""
    start = time.perf_counter()
    for pose in poses:
        renderer.camera.matrix_world = Matrix(pose.tolist())
        bpy.ops.render.render(write_still=False)
    return (time.perf_counter() - start) / len(poses)


def _ours(renderer: BlenderRenderer, poses: np.ndarray) -> float:
    start = time.perf_counter()
    renderer.render(poses)
    return (time.perf_counter() - start) / len(poses)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=40, help="frames per measurement")
    parser.add_argument("--category", default="chair", help="procedural category to render")
    args = parser.parse_args()

    ref = procedural_objects([args.category], instances_per_category=1)[0]
    poses = look_at_directions(view_anchors(canonical_anchors(2)[:1], 2)[0], DEFAULT_RADIUS_M)
    poses = np.concatenate([poses] * (args.frames // len(poses) + 1))[: args.frames]
    print(f"object {ref.name}, {args.frames} frames per measurement, Cycles on the CPU")
    print(f"{'px':>5} {'samples':>7} {'renderer fps':>13} {'bare fps':>9} {'ratio':>6}")
    per_frame_64_4 = None
    for resolution in (64, 128, 256):
        for samples in (4, 16):
            with BlenderRenderer(RenderSettings(resolution_px=resolution, samples=samples)) as renderer:
                renderer.load(ref)
                renderer.render(poses[:3])  # warm-up: kernels, BVH, shaders
                # Interleave the two loops so that machine noise hits both alike.
                ours, bare = [], []
                for _ in range(2):
                    ours.append(_ours(renderer, poses))
                    bare.append(_bare_loop(renderer, poses))
                ours_s, bare_s = min(ours), min(bare)
                print(f"{resolution:>5} {samples:>7} {1 / ours_s:>13.1f} {1 / bare_s:>9.1f} {ours_s / bare_s:>6.2f}")
                if (resolution, samples) == (64, 4):
                    per_frame_64_4 = ours_s

    with BlenderRenderer(RenderSettings(resolution_px=64, samples=4)) as renderer:
        start = time.perf_counter()
        for index in range(5):
            renderer.load(procedural_objects([args.category], instances_per_category=index + 1)[index])
        load_s = (time.perf_counter() - start) / 5
    frames_per_object = 48 + 48 * 48
    object_s = load_s + frames_per_object * per_frame_64_4
    print(
        f"NUM protocol at 64 px, 4 samples: {frames_per_object} frames per object, load {load_s * 1000:.0f} ms, "
        f"{object_s:.1f} s per object = {3600 / object_s:.0f} objects per hour per process"
    )


if __name__ == "__main__":
    main()
