"""UPNet sees the same tensor for the same render in training and in selection (``pun_lightning.views``)."""

import numpy as np
import pytest
import torch

from data_gen.config import config_from_dict
from data_gen.generate import ObjectProcessor
from pun_lightning.app.blender_environment import BlenderEnvironment
from pun_lightning.avs.environment import BankEnvironment
from pun_lightning.avs.selectors import ModelUMaps
from pun_lightning.formats import shards
from pun_lightning.formats.banks import save_bank
from pun_lightning.training import NUMDataModule, UPNet
from pun_lightning.training.datamodule import SampleDecoder
from pun_lightning.views import Views, composite_on_white, to_uint8

pytestmark = pytest.mark.blender
SIZE = 32


def test_training_and_selection_feed_upnet_identical_tensors_for_the_same_render(tmp_path):
    config = config_from_dict({"out_dir": str(tmp_path / "data"), "input_views": [3, 20, 41], "nsides": [1],
                               "objects": {"categories": ["chair"], "instances_per_category": 1},
                               "render": {"resolution_px": SIZE, "samples": 4}})  # fmt: skip
    ref = config.objects.refs()[0]
    data = NUMDataModule(image_size=SIZE)
    transform = data.input_transform()
    tiny = {"img_size": SIZE, "patch_size": 8, "depth": 1, "embed_dim": 32, "num_heads": 2}
    model = UPNet("vit_tiny_patch16_224", num_anchors=12, backbone_kwargs=tiny)
    umaps = ModelUMaps(model, transform)

    # training: the input.png members that generate writes, through the DataModule's decoder (uint8, in the
    # workers) and its on_after_batch_transfer (the transform, on the device)
    processor = ObjectProcessor(config)
    samples = list(processor.samples(ref))
    decoder = SampleDecoder(shards.umap_key("psnr", 1), 12)
    pixels = torch.stack([decoder(sample)["image"] for sample in samples])
    assert pixels.dtype == torch.uint8 and pixels.shape == (3, 3, SIZE, SIZE)
    training = data.on_after_batch_transfer({"image": pixels}, 0)["image"]
    assert training.dtype == torch.float32 and training.shape == (3, 3, SIZE, SIZE)
    # selection from a view bank holding the same renders (8-bit RGBA on disk), and rendered on demand
    inputs = processor.render_inputs(ref)
    vertices, faces = processor.renderer.mesh_arrays()
    processor.close()
    bank = BankEnvironment(save_bank(tmp_path / "bank", {"object": {"name": ref.name}, "radius_m": config.radius_m,
                                                          "fov_deg": 30.0, "resolution_px": SIZE},
                                     inputs, inputs, vertices, faces))  # fmt: skip
    from_bank = bank.observe(inputs.directions)
    np.testing.assert_array_equal(from_bank.c2w, inputs.c2w)
    environment = BlenderEnvironment(ref, config.render, radius_m=config.radius_m, seed=0)
    try:
        rendered = environment.observe_poses(inputs.c2w)
    finally:
        environment.close()

    assert torch.equal(umaps.inputs(from_bank), training)
    assert torch.equal(umaps.inputs(rendered), training)
    # why the bank stores the image: re-compositing its 8-bit RGBA moves edge pixels by a level
    again = to_uint8(composite_on_white(from_bank.rgba))
    assert np.any(again != from_bank.image) and np.abs(again.astype(int) - from_bank.image).max() == 1


def test_views_make_their_upnet_image_from_float_colour_and_check_a_given_one():
    rgba = np.zeros((1, 2, 2, 4), np.float32)
    rgba[0, 0, 0] = (0.3, 0.6, 0.9, 0.5)  # half covered: 0.3·0.5 + 0.5 = 0.65 → 165.75 → 166
    views = Views(np.eye(4)[None], rgba, np.full((1, 2, 2), np.inf, np.float32), np.eye(3))
    assert views.image.dtype == np.uint8 and tuple(views.image[0, 0, 0]) == (166, 204, 242)
    assert tuple(views.image[0, 1, 1]) == (255, 255, 255)  # background: white
    assert views[0].image.shape == (1, 2, 2, 3) and Views.concatenate([views, views]).image.shape == (2, 2, 2, 3)
    with pytest.raises(ValueError, match="image must be uint8"):
        Views(views.c2w, views.rgba, views.depth, views.intrinsics, views.image.astype(np.float32))


@pytest.mark.parametrize(
    ("backbone", "image_size", "shape"),
    [
        ("vit_tiny_patch16_224", 64, (64, 64)),
        ("vit_small_patch16_224", None, (64, 64)),
        ("vit_small_patch16_224", None, (50, 80)),
        ("vit_tiny_patch16_224", 32, (64, 64)),
    ],
)
def test_the_batched_transform_gives_timms_pil_transform_but_for_the_rounding_of_resized_pixels(
    backbone, image_size, shape
):
    import timm
    from PIL import Image
    from timm.data import create_transform, resolve_data_config

    from pun_lightning.views import channels_first

    config = resolve_data_config({}, pretrained_cfg=timm.get_pretrained_cfg(backbone).to_dict())
    if image_size is not None:
        config.update(input_size=(3, image_size, image_size), crop_pct=1.0)
    reference = create_transform(**config, is_training=False)  # what the workers ran on PIL images before
    transform = NUMDataModule(backbone=backbone, image_size=image_size).input_transform()
    noise = np.random.default_rng(0).integers(0, 256, (4, *shape, 3), dtype=np.uint8)  # overshoots: clipped per pass
    expected = torch.stack([reference(Image.fromarray(image)) for image in noise])
    batched = transform(channels_first(noise))
    assert batched.shape == expected.shape == (4, 3, config["input_size"][1], config["input_size"][2])
    levels = (batched - expected).abs() * 255 * config["std"][0]
    if image_size == 64 and shape == (64, 64):  # no resize: the same tensor bit for bit
        assert torch.equal(batched, expected)
    else:
        assert levels.max() <= 2.0 + 1e-4 and (levels > 1e-3).float().mean() < 0.01  # rounding: 2 levels at most
    with pytest.raises(ValueError, match="uint8"):
        transform(batched)
