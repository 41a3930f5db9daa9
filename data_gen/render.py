"""Blender (bpy) renderer: load one object once, render a batch of camera poses without reloading.

The only module of the project that imports ``bpy``. Poses and intrinsics are those of
``pun_lightning.geometry`` (OpenGL/Blender camera-to-world matrices, square images, field of view
across the width), so a Blender camera takes a pose matrix unchanged.

A render is a ``pun_lightning.views.Views``:

- ``rgba``: straight (un-premultiplied) colour and alpha, float32 in [0, 1]. Colour is sRGB-encoded
  by default (what Blender's "Standard" view transform writes to a PNG), or linear with
  ``color_space="linear"``. ``Views.on_white`` composites it on white, ``α·rgb + (1 − α)``, in the
  same colour space (for sRGB this is what viewing the RGBA PNG on a white page gives, and what the
  reference's "alpha-0 pixels to white" preprocessing approximates); ``Views.mask`` is ``α ≥ 0.5``.
- ``depth``: metric depth along the camera's −Z (Cycles' Z pass), float32, ``inf`` where no surface
  was hit.

How arrays come back: headless bpy never executes compositor Viewer nodes and exposes no pixels of
the Render Result, so each frame is written as one uncompressed multilayer EXR into a private
temporary folder in memory-backed ``/dev/shm`` where it exists (the system temp folder otherwise),
read back with OpenEXR, and overwritten by the next frame; the folder is removed on ``close()``.
``benchmarks/render.py`` measures the cost against a bare render loop.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import shutil
import sys
import tempfile
import warnings
from collections.abc import Iterable, Iterator
from pathlib import Path

import bpy
import numpy as np
import OpenEXR
from mathutils import Matrix

from data_gen.objects.mesh import Material, ObjectMesh, normalization, write_ply
from data_gen.objects.procedural import make_object
from data_gen.objects.sources import ObjectLoadError, ObjectRef
from data_gen.objects.validate import missing_obj_textures, non_finite_vertex_count
from data_gen.settings import RenderDeviceError, RenderSettings
from pun_lightning.geometry import intrinsics, look_at
from pun_lightning.views import Views

_BACKGROUND_DEPTH = 1e9  # Cycles writes ~1e10 where a ray hits nothing
_OBJECT_COLLECTION = "pun_object"


@dataclasses.dataclass(frozen=True)
class LoadedObject:
    """What ``load`` did: the object, and warnings such as textures that were missing."""

    ref: ObjectRef
    num_vertices: int
    num_faces: int
    warnings: tuple[str, ...] = ()


def srgb_encode(linear: np.ndarray) -> np.ndarray:
    """Linear RGB in [0, 1] → sRGB-encoded (IEC 61966-2-1 transfer function)."""
    linear = np.clip(linear, 0.0, 1.0)
    return np.where(linear <= 0.0031308, 12.92 * linear, 1.055 * np.power(linear, 1.0 / 2.4) - 0.055)


class BlenderRenderer:
    """One Blender scene: a camera, lights and at most one object at a time.

    Use as a context manager, or call ``close()``. Not thread-safe (bpy has one global scene); run one
    renderer per process.
    """

    def __init__(self, settings: RenderSettings | None = None):
        self.settings = settings or RenderSettings()
        self._object_ref: ObjectRef | None = None
        shm = Path("/dev/shm")
        self._frame_dir = Path(
            tempfile.mkdtemp(prefix="pun-render-", dir=shm if shm.is_dir() and os.access(shm, os.W_OK) else None)
        )
        self._frame_path = self._frame_dir / "frame.exr"
        self._setup_scene()

    # -- scene ------------------------------------------------------------------------------------

    def _setup_scene(self) -> None:
        settings = self.settings
        bpy.ops.wm.read_factory_settings(use_empty=True)
        scene = bpy.context.scene
        self.scene = scene
        render = scene.render
        render.engine = "CYCLES"
        render.resolution_x = render.resolution_y = settings.resolution_px
        render.resolution_percentage = 100
        render.film_transparent = True
        render.use_persistent_data = True  # keep the BVH and shaders between frames of one object
        render.use_compositing = False
        render.use_sequencer = False
        if settings.threads > 0:
            render.threads_mode = "FIXED"
            render.threads = settings.threads
        image = render.image_settings
        image.media_type = "MULTI_LAYER_IMAGE"
        image.color_depth = "32"
        image.exr_codec = "NONE"
        render.filepath = str(self._frame_path)
        render.use_file_extension = False
        scene.view_settings.view_transform = "Standard"

        cycles = scene.cycles
        cycles.samples = settings.samples
        cycles.use_adaptive_sampling = False
        cycles.use_denoising = settings.denoise
        cycles.max_bounces = 4
        cycles.use_animated_seed = True  # sampling seed = f(frame); render(seed=...) sets the frame
        if settings.device == "GPU":
            self._enable_gpu()
        else:
            cycles.device = "CPU"

        view_layer = scene.view_layers[0]
        view_layer.use_pass_combined = True
        view_layer.use_pass_z = True

        camera_data = bpy.data.cameras.new("pun_camera")
        camera_data.sensor_fit = "HORIZONTAL"
        camera_data.angle = np.radians(settings.fov_deg)
        camera_data.clip_start = 0.01
        camera_data.clip_end = 100.0
        self.camera = bpy.data.objects.new("pun_camera", camera_data)
        scene.collection.objects.link(self.camera)
        scene.camera = self.camera

        world = bpy.data.worlds.new("pun_world")
        scene.world = world
        if bpy.app.version < (5, 0):  # always on (and deprecated) from 5.0
            world.use_nodes = True
        background = world.node_tree.nodes["Background"]
        background.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
        background.inputs["Strength"].default_value = 0.6

        sun = bpy.data.lights.new("pun_key", type="SUN")
        sun.energy = 2.5
        sun.angle = np.radians(10.0)
        key = bpy.data.objects.new("pun_key", sun)
        direction = np.array([0.5, -0.7, 1.0])  # towards the light
        key.matrix_world = _track_matrix(direction)
        scene.collection.objects.link(key)
        if settings.lighting == "num_light":
            point = bpy.data.lights.new("pun_num_light", type="POINT")
            point.energy = 1000.0
            point.color = (1.0, 1.0, 1.0)
            lamp = bpy.data.objects.new("pun_num_light", point)
            lamp.location = (2.0, -2.0, 3.0)
            scene.collection.objects.link(lamp)

        self._collection = bpy.data.collections.new(_OBJECT_COLLECTION)
        scene.collection.children.link(self._collection)

    def _enable_gpu(self) -> None:
        preferences = bpy.context.preferences.addons["cycles"].preferences
        for backend in ("OPTIX", "CUDA", "HIP", "METAL", "ONEAPI"):
            try:
                preferences.compute_device_type = backend
            except TypeError:
                continue
            preferences.get_devices()
            devices = [d for d in preferences.devices if d.type == backend]
            if devices:
                for device in preferences.devices:
                    device.use = device.type == backend
                self.scene.cycles.device = "GPU"
                return
        raise RenderDeviceError("render device GPU was asked for, but Cycles finds no GPU (tried OPTIX, CUDA, "
                                "HIP, METAL and ONEAPI); render on the CPU (--render.device CPU; a bank "
                                "config's --device CPU)")  # fmt: skip

    # -- objects ----------------------------------------------------------------------------------

    def _clear_object(self) -> None:
        for obj in list(self._collection.objects):
            bpy.data.objects.remove(obj, do_unlink=True)
        bpy.data.orphans_purge(do_local_ids=True, do_linked_ids=True, do_recursive=True)
        self._object_ref = None

    def load(self, ref: ObjectRef) -> LoadedObject:
        """Replace the scene's object with ``ref``: centred, with bounding-box diagonal ``ref.scale`` (PROTOCOL §1).

        Raises:
            ObjectLoadError: missing or unreadable file, no faces, NaN/infinite vertices.
        """
        self._clear_object()
        try:
            if ref.source == "procedural":
                notes = self._add_mesh(make_object(ref.category, ref.index, ref.seed).transformed(ref.scale, 0.0), ref)
            else:
                notes = self._import_file(ref)
            vertices, faces = self.mesh_arrays()
        except ObjectLoadError:
            self._clear_object()
            raise
        self._object_ref = ref
        for note in notes:
            warnings.warn(note, stacklevel=2)
        return LoadedObject(ref, len(vertices), len(faces), tuple(notes))

    def _add_mesh(self, mesh: ObjectMesh, ref: ObjectRef) -> list[str]:
        vertices, faces, material_index = mesh.merged()
        if len(faces) == 0:
            raise ObjectLoadError(ref, "the mesh has no faces")
        data = bpy.data.meshes.new(ref.name)
        data.from_pydata(vertices.tolist(), [], faces.tolist())
        for material in mesh.materials:
            data.materials.append(_principled_material(material))
        data.polygons.foreach_set("material_index", material_index.astype(np.int32))
        data.update()
        self._collection.objects.link(bpy.data.objects.new(ref.name, data))
        return []

    def _import_file(self, ref: ObjectRef) -> list[str]:
        path = ref.path
        if path is None or not Path(path).is_file():
            raise ObjectLoadError(ref, "file not found")
        suffix = Path(path).suffix.lower()
        importers = {
            ".obj": lambda: bpy.ops.wm.obj_import(filepath=str(path)),  # forward −Z, up Y: Y-up → Z-up
            ".glb": lambda: bpy.ops.import_scene.gltf(filepath=str(path)),  # glTF is Y up; converted
            ".gltf": lambda: bpy.ops.import_scene.gltf(filepath=str(path)),
            ".ply": lambda: bpy.ops.wm.ply_import(filepath=str(path)),  # taken as Z up
            ".stl": lambda: bpy.ops.wm.stl_import(filepath=str(path)),
        }
        if suffix not in importers:
            raise ObjectLoadError(ref, f"unreadable format {suffix!r}; readable: {', '.join(importers)}")
        try:  # Blender's importers turn NaN into 0 silently: scan the raw coordinates first
            non_finite = non_finite_vertex_count(path)
        except (ValueError, OSError) as error:
            raise ObjectLoadError(ref, f"unreadable {suffix} file: {error}") from error
        if non_finite:
            raise ObjectLoadError(ref, f"{non_finite} vertices have NaN or infinite coordinates")
        notes = []
        if suffix == ".obj":
            notes += [
                f"{ref.name}: texture {texture!r} is missing; rendering with the material colour"
                for texture in missing_obj_textures(path)
            ]
        images_before = set(bpy.data.images)
        objects_before = set(bpy.data.objects)
        try:
            result = importers[suffix]()
        except (RuntimeError, ValueError, OSError) as error:
            self._remove_objects(set(bpy.data.objects) - objects_before)
            raise ObjectLoadError(ref, f"the {suffix} importer failed: {str(error).strip()}") from error
        new_objects = set(bpy.data.objects) - objects_before
        if "FINISHED" not in result:
            self._remove_objects(new_objects)
            raise ObjectLoadError(ref, f"the {suffix} importer returned {sorted(result)}")
        meshes = [obj for obj in new_objects if obj.type == "MESH"]
        self._remove_objects(new_objects - set(meshes))
        for obj in meshes:
            matrix = obj.matrix_world.copy()
            for collection in list(obj.users_collection):
                collection.objects.unlink(obj)
            self._collection.objects.link(obj)
            obj.parent = None
            obj.matrix_world = matrix
        if not meshes or sum(len(obj.data.polygons) for obj in meshes) == 0:
            raise ObjectLoadError(ref, "the file has no faces")
        notes += self._drop_missing_textures(ref, set(bpy.data.images) - images_before)

        vertices = np.concatenate([_world_vertices(obj) for obj in meshes])
        try:
            scale, offset = normalization(vertices, source=str(path))
        except ValueError as error:
            raise ObjectLoadError(ref, str(error).split(": ", 1)[-1]) from error
        scale *= ref.scale  # unit diagonal, then the world's object size
        normalize = Matrix.Diagonal((scale, scale, scale, 1.0)) @ Matrix.Translation(offset.tolist())
        for obj in meshes:
            obj.matrix_world = normalize @ obj.matrix_world
        return notes

    @staticmethod
    def _remove_objects(objects: Iterable) -> None:
        for obj in objects:
            bpy.data.objects.remove(obj, do_unlink=True)

    @staticmethod
    def _drop_missing_textures(ref: ObjectRef, images: set) -> list[str]:
        """Unlink image textures whose file failed to load, so the material colour shows."""
        notes = []
        for image in images:
            if image.has_data or image.source != "FILE":
                continue
            try:
                image.reload()
                _ = image.pixels[0]
                if image.has_data:
                    continue
            except (RuntimeError, IndexError):
                pass
            for material in bpy.data.materials:
                if not material.node_tree:
                    continue
                for node in material.node_tree.nodes:
                    if node.type == "TEX_IMAGE" and node.image == image:
                        for output in node.outputs:
                            for link in list(output.links):
                                material.node_tree.links.remove(link)
            notes.append(f"{ref.name}: texture {image.filepath!r} is missing; rendering with the material colour")
        return notes

    def mesh_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """The loaded object's normalised world-space triangles: (V, 3) float64, (F, 3) int64."""
        all_vertices, all_faces, offset = [], [], 0
        for obj in self._collection.objects:
            if obj.type != "MESH":
                continue
            mesh = obj.data
            mesh.calc_loop_triangles()
            triangles = np.empty(3 * len(mesh.loop_triangles), dtype=np.int32)
            mesh.loop_triangles.foreach_get("vertices", triangles)
            vertices = _world_vertices(obj)
            all_vertices.append(vertices)
            all_faces.append(triangles.reshape(-1, 3).astype(np.int64) + offset)
            offset += len(vertices)
        if not all_vertices:
            return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
        return np.concatenate(all_vertices), np.concatenate(all_faces)

    def export_mesh(self, path: str | Path) -> Path:
        """Write the loaded, normalised object as a binary PLY (for coverage and mesh metrics)."""
        vertices, faces = self.mesh_arrays()
        return write_ply(path, vertices, faces)

    # -- rendering --------------------------------------------------------------------------------

    @property
    def intrinsics(self) -> np.ndarray:
        """(3, 3) ``K`` of every render."""
        return intrinsics(self.settings.fov_deg, self.settings.resolution_px)

    def render(self, c2w: np.ndarray, seed: int = 0, samples: int | None = None) -> Views:
        """Render the loaded object at (N, 4, 4) or (4, 4) camera-to-world poses.

        ``seed`` is Cycles' sampling seed: the same pose, object and seed give the same pixels; another
        seed gives an independent render (other sampling noise) of the same view. ``samples`` renders
        these poses with another sample count than the settings' (a cleaner ground truth).

        Cycles' persistent data silently ignores a change of ``cycles.samples`` (or ``cycles.seed``)
        once the scene is synced: the frames come out bit for bit as before. So another sample count
        is rendered with persistent data off (every frame syncs the scene again), and both are restored
        afterwards; the next renders at the settings' samples are identical to those before.
        """
        if self._object_ref is None:
            raise RuntimeError("no object is loaded; call load(ref) first")
        if samples is not None and samples != self.settings.samples:
            if samples < 1:
                raise ValueError(f"samples must be positive, got {samples}")
            render = self.scene.render
            self.scene.cycles.samples, render.use_persistent_data = samples, False
            try:
                return self.render(c2w, seed)
            finally:
                self.scene.cycles.samples, render.use_persistent_data = self.settings.samples, True
        # Persistent data ignores changes of cycles.seed; the animated seed follows the frame number.
        if self.scene.frame_current != seed + 1:
            self.scene.frame_set(seed + 1)
        poses = np.asarray(c2w, dtype=np.float64).reshape(-1, 4, 4)
        frames = [self._render_one(pose) for pose in poses]
        combined = np.stack([frame[0] for frame in frames])
        depth = np.stack([frame[1] for frame in frames])
        return _to_views(combined, depth, poses, self.intrinsics, self.settings.color_space)

    def _render_one(self, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        self.camera.matrix_world = Matrix(pose.tolist())
        with _blender_stdout_silenced():  # Blender prints a "Saved: ..." line per frame
            bpy.ops.render.render(write_still=True)
        return read_frame(self._frame_path)

    def close(self) -> None:
        """Remove the object and the temporary frame folder."""
        if self._frame_dir.exists():
            shutil.rmtree(self._frame_dir, ignore_errors=True)

    def __enter__(self) -> BlenderRenderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


@contextlib.contextmanager
def _blender_stdout_silenced() -> Iterator[None]:
    """Send file descriptor 1 to /dev/null (Blender's C code prints there); errors still raise."""
    sys.stdout.flush()
    saved = os.dup(1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


def read_frame(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """A Blender multilayer EXR → (H, W, 4) premultiplied linear RGBA and (H, W) Z pass, float32, rows top first."""
    channels: dict[str, np.ndarray] = {}
    with OpenEXR.File(str(path), separate_channels=True) as exr:
        for part in exr.parts:
            for name, channel in part.channels.items():
                channels[name.split(".", 1)[-1]] = channel.pixels  # drop the view-layer prefix
    try:
        combined = np.stack([channels[f"Combined.{c}"] for c in "RGBA"], axis=-1).astype(np.float32)
        depth = channels["Depth.Z"].astype(np.float32)
    except KeyError as error:
        raise RuntimeError(f"{path}: render has no {error} channel; channels: {sorted(channels)}") from error
    return combined, depth


def _to_views(combined: np.ndarray, depth: np.ndarray, poses: np.ndarray, k: np.ndarray, color_space: str) -> Views:
    alpha = np.clip(combined[..., 3:4], 0.0, 1.0)
    straight = np.where(alpha > 1e-6, combined[..., :3] / np.maximum(alpha, 1e-6), 0.0)
    color = srgb_encode(straight) if color_space == "srgb" else np.clip(straight, 0.0, 1.0)
    color = color.astype(np.float32)
    rgba = np.concatenate([color, alpha], axis=-1)
    depth = np.where(depth < _BACKGROUND_DEPTH, depth, np.inf).astype(np.float32)
    return Views(poses, rgba, depth, k)


def _world_vertices(obj) -> np.ndarray:
    count = len(obj.data.vertices)
    local = np.empty(3 * count, dtype=np.float64)
    obj.data.vertices.foreach_get("co", local)
    matrix = np.array(obj.matrix_world)
    return local.reshape(-1, 3) @ matrix[:3, :3].T + matrix[:3, 3]


def _track_matrix(direction: np.ndarray) -> Matrix:
    """A rotation whose −Z points away from ``direction`` (a sun shining from ``direction``)."""
    pose = look_at(direction / np.linalg.norm(direction))
    return Matrix(pose.tolist())


def _principled_material(material: Material):
    """A Blender material for ``material``: Principled BSDF, optionally with a procedural texture."""
    blender = bpy.data.materials.new("pun_material")
    if bpy.app.version < (5, 0):  # always on (and deprecated) from 5.0
        blender.use_nodes = True
    tree = blender.node_tree
    bsdf = tree.nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = (*material.base_color, 1.0)
    bsdf.inputs["Roughness"].default_value = material.roughness
    bsdf.inputs["Metallic"].default_value = material.metallic
    if material.texture is None:
        return blender
    coordinates = tree.nodes.new("ShaderNodeTexCoord")
    mapping = tree.nodes.new("ShaderNodeMapping")
    mapping.inputs["Scale"].default_value = (material.texture_scale,) * 3
    tree.links.new(coordinates.outputs["Object"], mapping.inputs["Vector"])
    node_type = {
        "checker": "ShaderNodeTexChecker",
        "noise": "ShaderNodeTexNoise",
        "wave": "ShaderNodeTexWave",
        "brick": "ShaderNodeTexBrick",
    }
    texture = tree.nodes.new(node_type[material.texture])
    tree.links.new(mapping.outputs["Vector"], texture.inputs["Vector"])
    ramp = tree.nodes.new("ShaderNodeValToRGB")
    ramp.color_ramp.elements[0].color = (*material.base_color, 1.0)
    ramp.color_ramp.elements[1].color = (*material.texture_color, 1.0)
    tree.links.new(texture.outputs["Fac"], ramp.inputs["Fac"])
    tree.links.new(ramp.outputs["Color"], bsdf.inputs["Base Color"])
    return blender


@dataclasses.dataclass(frozen=True)
class Failure:
    """An object that could not be rendered, with the reason."""

    ref: ObjectRef
    reason: str


def render_objects(
    renderer: BlenderRenderer, refs: Iterable[ObjectRef], c2w: np.ndarray, failures: list[Failure]
) -> Iterator[tuple[LoadedObject, Views]]:
    """Load and render each object at the same poses; a broken object is reported, appended to
    ``failures`` and skipped, and the run continues with the next one."""
    for ref in refs:
        try:
            loaded = renderer.load(ref)
        except ObjectLoadError as error:
            warnings.warn(str(error), stacklevel=2)
            failures.append(Failure(ref, str(error)))
            continue
        yield loaded, renderer.render(c2w)
