"""Depth splatting and image metrics without Blender: hand-made views with known answers."""

import numpy as np
import pytest
import torch

from data_gen.synthesize import DepthSplatSynthesizer
from pun_lightning.geometry import intrinsics, look_at_directions
from pun_lightning.metrics import HIGHER_IS_CERTAIN, ImageMetrics, check_metric, load_lpips_vgg, uncertainty_sign
from pun_lightning.views import Views


def _square_view(size=32):
    """A camera on +X looking at a fronto-parallel textured square at the origin (depth = radius)."""
    pose = look_at_directions(np.array([[1.0, 0.0, 0.0]]))[0]
    rgb = np.zeros((size, size, 3), np.float32)
    rgb[..., 0] = np.linspace(0, 1, size)[None, :]
    rgb[..., 1] = np.linspace(0, 1, size)[:, None]
    alpha = np.zeros((size, size), np.float32)
    alpha[8:24, 8:24] = 1.0
    depth = np.where(alpha > 0, 2.732, np.inf).astype(np.float32)
    return _view(rgb, alpha, depth, pose, intrinsics(30.0, size))


def _view(rgb, alpha, depth, pose, k) -> Views:
    """One view from its colour, alpha, depth, pose and intrinsics."""
    rgba = np.concatenate([rgb, alpha[..., None]], axis=-1).astype(np.float32)
    return Views(pose[None], rgba[None], depth[None].astype(np.float32), k)


def test_splatting_at_the_input_pose_reproduces_the_input():
    view = _square_view()
    image = DepthSplatSynthesizer()(view, view.c2w)[0]
    expected = view.on_white[0]
    np.testing.assert_allclose(image, expected, atol=1e-6)


def test_splatting_from_behind_sees_nothing_new_and_holes_are_white():
    view = _square_view()
    behind = look_at_directions(np.array([[-1.0, 0.0, 0.0]]))[0]
    image = DepthSplatSynthesizer()(view, np.stack([view.c2w[0], behind]))
    assert image.shape == (2, 32, 32, 3)
    # The square seen from behind is a mirror image, still covering the centre, white elsewhere.
    assert np.all(image[1][:8] == 1.0) and not np.all(image[1][12:20, 12:20] == 1.0)
    np.testing.assert_allclose(image[1][12:20, 12:20], image[0][12:20, 12:20][:, ::-1], atol=0.1)


def test_nearer_surface_wins():
    view = _square_view()
    rgb, alpha, depth = view.rgba[0, ..., :3], view.rgba[0, ..., 3], view.depth[0].copy()
    depth[8:24, 8:16] = 2.5  # the left half is nearer; seen from the side it must occlude the right half
    near = _view(rgb, alpha, depth, view.c2w[0], view.intrinsics)
    side = look_at_directions(np.array([[1.0, -0.6, 0.0]]))[0]
    left_only = _view(rgb, np.where(np.arange(32)[None, :] < 16, alpha, 0), depth, view.c2w[0], view.intrinsics)
    full, reference = DepthSplatSynthesizer()(near, side[None])[0], DepthSplatSynthesizer()(left_only, side[None])[0]
    covered = (reference < 1).any(axis=-1)
    np.testing.assert_allclose(full[covered], reference[covered], atol=1e-6)


def test_metric_directions_are_defined_once():
    assert HIGHER_IS_CERTAIN == {"psnr": True, "ssim": True, "mse": False, "lpips": False}
    assert uncertainty_sign("psnr") == -1 and uncertainty_sign("lpips") == 1
    with pytest.raises(ValueError, match="unknown metric 'psrn'"):
        check_metric("psrn")


def test_image_metrics_hand_values():
    target = torch.full((2, 16, 16, 3), 0.5)
    prediction = target.clone()
    prediction[1] += 0.1  # MSE 0.01 → PSNR 20 dB
    values = ImageMetrics()(prediction, target)
    assert set(values) == {"psnr", "ssim", "mse"}
    np.testing.assert_allclose(values["mse"], [0.0, 0.01], atol=1e-7)
    np.testing.assert_allclose(values["psnr"], [100.0, 20.0], atol=1e-4)
    assert values["ssim"][0] == pytest.approx(1.0) and values["ssim"][1] < 1.0
    assert "left out, not zeroed" in ImageMetrics().lpips_unavailable_reason


@pytest.mark.slow  # builds VGG-16 twice (about 20 s)
def test_lpips_from_a_local_weights_file(tmp_path):
    from torchmetrics.functional.image.lpips import _LPIPS

    torch.manual_seed(0)
    path = tmp_path / "lpips_vgg.pth"
    torch.save(_LPIPS(pretrained=True, net="vgg", pnet_rand=True).state_dict(), path)
    metrics = ImageMetrics(lpips_weights=path)
    assert metrics.available == ("psnr", "ssim", "mse", "lpips") and metrics.lpips_unavailable_reason is None
    a, b = torch.rand(2, 32, 32, 3), torch.rand(2, 32, 32, 3)
    values = metrics(a, b)
    assert torch.all(values["lpips"] > 0) and metrics(a, a)["lpips"].abs().max() < 1e-6
    # torchvision's vgg16 layout (features.N.*) maps into the LPIPS backbone's slices.
    network = load_lpips_vgg(path)
    features = {
        f"features.{key.split('.', 2)[2]}": value
        for key, value in network.state_dict().items()
        if key.startswith("net.slice")
    }
    torchvision_path = tmp_path / "vgg16.pth"
    torch.save(features, torchvision_path)
    np.testing.assert_allclose(ImageMetrics(lpips_weights=torchvision_path)(a, b)["lpips"], values["lpips"], rtol=1e-5)
    with pytest.raises(FileNotFoundError, match=r"lpips_weights: .*absent.pth does not exist"):
        ImageMetrics(lpips_weights=tmp_path / "absent.pth")
    torch.save({"something": torch.zeros(1)}, tmp_path / "wrong.pth")
    with pytest.raises(ValueError, match="does not fit LPIPS-VGG"):
        ImageMetrics(lpips_weights=tmp_path / "wrong.pth")


def test_umap_polar_figure(tmp_path):
    from pun_lightning.geometry import canonical_anchors, view_anchors
    from pun_lightning.plots import umap_comparison_figure

    anchors = view_anchors(np.array([0.3, 0.2, 0.9]), 2)
    target = np.linspace(15, 25, 48)
    figure = umap_comparison_figure(anchors, target + 1.0, target, "psnr", "test")
    figure.savefig(tmp_path / "umap.png")
    assert (tmp_path / "umap.png").stat().st_size > 10_000
    assert len(canonical_anchors(2)) == 48


@pytest.mark.slow  # builds AlexNet twice
def test_lpips_alexnet_from_torchvision_weights_is_an_evaluation_column_only(tmp_path):
    import torchvision

    from pun_lightning.metrics import load_lpips

    torch.manual_seed(0)
    path = tmp_path / "alexnet-owt-7be5be79.pth"
    torch.save(torchvision.models.alexnet(weights=None).state_dict(), path)  # torchvision's layout, random weights
    metrics = ImageMetrics(lpips_alex_weights=path)
    assert metrics.available == ("psnr", "ssim", "mse")  # not a UMap metric; VGG stays the labels' LPIPS
    a, b = torch.rand(2, 32, 32, 3), torch.rand(2, 32, 32, 3)
    values = metrics(a, b)
    assert "lpips" not in values and torch.all(values["lpips_alex"] > 0)
    assert metrics(a, a)["lpips_alex"].abs().max() < 1e-6
    network = load_lpips(path, "alex")
    assert torch.equal(network.net.slice1[0].weight, torch.load(path)["features.0.weight"])
    with pytest.raises(ValueError, match=r"lpips_alex_weights: .* does not fit LPIPS-AlexNet"):
        bad = tmp_path / "vgg.pth"
        torch.save({"features.0.weight": torch.zeros(64, 3, 3, 3)}, bad)
        load_lpips(bad, "alex")
