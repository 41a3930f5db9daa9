"""Shared fixtures: a tiny NUM-format dataset written with numpy (no Blender), in the real shard format."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from data_gen.shards import ShardWriter, write_manifest
from pun_lightning.formats import shards as schema
from pun_lightning.geometry import canonical_anchors, intrinsics, look_at_directions


def write_tiny_dataset(
    root: Path, objects_per_split=None, views: int = 4, size: int = 32, nsides=(2,), seed: int = 0, edit=None
) -> Path:
    """Shards whose UMaps are a learnable function of the image (a brightness pattern), per split.

    ``edit(sample)``, when given, may change each sample before it is written (a damaged dataset whose
    shards and manifest still agree).

    Each object has a colour; each of its views shows a square whose position follows the view; the
    PSNR map is 15 + 5·brightness + 2·cos(anchor angle) so a small network can fit it.
    """
    objects_per_split = objects_per_split or {"train": 6, "val": 2, "test": 2, "heldout": 2}
    rng = np.random.default_rng(seed)
    poses = look_at_directions(canonical_anchors(2))
    sidecars = []
    root.mkdir(parents=True, exist_ok=True)
    for split, count in objects_per_split.items():
        for chunk_index in range(count // 2):
            writer = ShardWriter(root, split, chunk_index)
            for local in range(2):
                name = f"{split}{chunk_index}{local}"
                category = "car" if split == "heldout" else "mug"
                colour = rng.uniform(0.2, 0.9, 3)
                for view in range(views):
                    image = np.ones((size, size, 3))
                    offset = 4 + 4 * view
                    image[offset : offset + 10, 8:24] = colour
                    brightness = float(colour.mean())
                    sample = {
                        "__key__": schema.sample_key(category, name, view),
                        schema.IMAGE_KEY: schema.encode_png(image),
                        schema.POSE_KEY: schema.encode_npy(poses[view]),
                        schema.INTRINSICS_KEY: schema.encode_npy(intrinsics(30.0, size)),
                        schema.META_KEY: json.dumps(
                            {
                                "view_index": view,
                                "category": category,
                                "instance_id": name,
                                "source": "test",
                                "frame": "z_up",
                                "radius_m": 2.732,
                            }
                        ).encode(),
                    }
                    for nside in nsides:
                        k = 12 * nside * nside
                        pattern = np.cos(np.linspace(0, np.pi, k) + view)
                        psnr = (15 + 5 * brightness + 2 * pattern).astype(np.float32)
                        sample[schema.umap_key("psnr", nside)] = schema.encode_npy(psnr)
                        sample[schema.umap_key("mse", nside)] = schema.encode_npy(
                            (10 ** (-psnr / 10)).astype(np.float32)
                        )
                    if edit is not None:
                        edit(sample)
                    writer.write(sample)
                writer.add_object(f"{category}/{name}")
            sidecars.append(writer.finish(metrics=["psnr", "mse"], lpips_unavailable_reason="test data"))
    header = {
        "config": {"test": True},
        "frame": "z_up",
        "image_size_px": size,
        "nsides": list(nsides),
        "views_per_object": views,
    }
    write_manifest(root, header, sidecars)
    return root


def pytest_collection_modifyitems(config, items):
    """Tests marked ``blender`` need bpy, which the README set-up installs: without it the run fails here,
    with how to install it, instead of skipping them."""
    if not any(item.get_closest_marker("blender") for item in items):
        return
    try:
        import bpy  # noqa: F401
    except ImportError as error:
        raise pytest.UsageError(
            f"tests marked 'blender' need bpy ({error}); the README set-up installs it: "
            'python3.11 -m venv .venv && . .venv/bin/activate && pip install -e ".[blender,dev]" '
            "(deselect them with -m 'not blender' to run without Blender)"
        ) from error


def pytest_collection_finish(session):
    """``-m gpu`` on a machine without a CUDA device ends here, in one line that says so, before a
    fixture renders anything (the tier's tests need the device; they would each fail)."""
    selected = [item for item in session.items if item.get_closest_marker("gpu")]
    if not selected:
        return
    import torch

    if not torch.cuda.is_available():
        many = len(selected) != 1
        tests = f"{len(selected)} test{'s' * many} marked 'gpu' need{'' if many else 's'}"
        pytest.exit(f"{tests} a CUDA device, and torch {torch.__version__} (built "
                    f"for CUDA {torch.version.cuda}) sees none here: run them on a machine with one "
                    "(nvidia-smi shows its driver)", returncode=1)  # fmt: skip


@pytest.fixture
def make_tiny_dataset():
    """``write_tiny_dataset`` itself, for tests that write a dataset of their own."""
    return write_tiny_dataset


@pytest.fixture(scope="session")
def tiny_dataset(tmp_path_factory) -> Path:
    return write_tiny_dataset(tmp_path_factory.mktemp("tiny_num") / "data")
