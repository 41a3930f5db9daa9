"""The held-out evaluation grid (``geometry.holdout_c2w``, a bank's ``holdout.npz``) and the masked PSNR."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
import torch

from pun_lightning.avs.environment import BankEnvironment
from pun_lightning.formats.banks import HOLDOUT_NPZ, BankError, find_banks, load_bank, load_holdout
from pun_lightning.geometry import eval_c2w, fibonacci_sphere, holdout_c2w
from pun_lightning.metrics import masked_psnr


def _directions(c2w: np.ndarray) -> np.ndarray:
    centres = c2w[:, :3, 3]
    return centres / np.linalg.norm(centres, axis=1, keepdims=True)


def test_the_holdout_grid_is_the_objects_own_and_aligns_with_nothing():
    grid = holdout_c2w(2.732, 48, "car/proc-0001")
    np.testing.assert_array_equal(grid, holdout_c2w(2.732, 48, "car/proc-0001"))  # the same object, the same grid
    assert not np.allclose(grid, holdout_c2w(2.732, 48, "car/proc-0002"))  # another object, another rotation
    np.testing.assert_allclose(np.linalg.norm(grid[:, :3, 3], axis=1), 2.732)
    directions = _directions(grid)
    cosines = directions @ directions.T
    assert cosines[~np.eye(48, dtype=bool)].max() < np.cos(np.radians(5))  # no pose repeated (the 40 repeat poles)
    for others in (fibonacci_sphere(512), _directions(eval_c2w(2.732))):  # a bank's candidates, the 40 poses
        closest = np.degrees(np.arccos(np.clip((directions @ others.T).max(), -1, 1)))
        assert closest > 0.01  # none is a candidate or a reference pose
    with pytest.raises(ValueError, match="at least one view"):
        holdout_c2w(2.732, 0, "car/proc-0001")


def test_masked_psnr_is_over_the_union_of_the_silhouettes():
    truth = torch.ones(1, 8, 8, 3)
    alpha = torch.zeros(1, 8, 8)
    truth[0, :2, :2] = 0.5
    alpha[0, :2, :2] = 1.0  # a 4-pixel object
    prediction = truth.clone()
    prediction[0, :2, :2] = 0.6  # its colour off by 0.1
    assert masked_psnr(prediction, truth, alpha).item() == pytest.approx(20.0, abs=1e-4)  # over the 4 pixels
    whole = -10 * torch.log10((prediction - truth).square().mean())
    assert whole.item() == pytest.approx(20.0 + 10 * np.log10(16), abs=1e-4)  # the frame dilutes it 16x
    prediction[0, 7, 7] = 0.6  # a floater in the background (0.4 off white) joins the rendered silhouette
    floater = -10 * np.log10((4 * 0.01 + 0.16) / 5)
    assert masked_psnr(prediction, truth, alpha).item() == pytest.approx(floater, abs=1e-4)
    prediction[0, 7, 7] = 1.0 - 0.5 / 255  # below an 8-bit level: background
    expected = -10 * np.log10((4 * 0.01 + (0.5 / 255) ** 2) / 4)
    assert masked_psnr(prediction, truth, alpha).item() == pytest.approx(expected, abs=1e-3)
    assert torch.isnan(masked_psnr(torch.ones(1, 4, 4, 3), torch.ones(1, 4, 4, 3), torch.zeros(1, 4, 4))).all()


@pytest.fixture(scope="module")
def holdout_bank(tiny_banks, tiny_data_config, tmp_path_factory):
    """One tiny bank, and its held-out grid of 12 views added by the bank command (only the grid is rendered)."""
    from data_gen.bank import BankConfig, make_banks

    folder = tmp_path_factory.mktemp("holdout")
    bank = find_banks(tiny_banks)[0]
    shutil.copytree(bank, folder / bank.name)
    before = (folder / bank.name / "bank.npz").read_bytes()
    config = BankConfig(str(folder), str(tiny_data_config), "test", max_objects=1, num_views=96, holdout_views=12)
    assert make_banks(config, progress=False)["banks"] == [bank.name]
    assert (folder / bank.name / "bank.npz").read_bytes() == before  # the bank itself was kept
    grid = folder / bank.name / HOLDOUT_NPZ
    stamp = grid.stat().st_mtime_ns
    make_banks(config, progress=False)  # a second run renders nothing
    assert grid.stat().st_mtime_ns == stamp
    return folder / bank.name


def test_a_bank_renders_its_holdout_grid_and_refuses_another(holdout_bank, tiny_data_config):
    from data_gen.bank import BankConfig, make_banks
    from data_gen.shards import FolderInUseError

    bank = load_bank(holdout_bank)
    views = BankEnvironment(holdout_bank).holdout_views(12)
    np.testing.assert_allclose(views.c2w, holdout_c2w(bank.meta["radius_m"], 12, bank.name), atol=1e-9)
    assert views.rgba.shape[1:3] == bank.eval_views.rgba.shape[1:3]
    assert (views.rgba[..., 3] > 0.5).any(axis=(1, 2)).all()  # the object is in every frame
    with pytest.raises(BankError, match=r"holdout\.npz: its 12 poses are not .* grid of 8 views.*holdout_views: 8"):
        load_holdout(bank, 8)
    other = BankConfig(str(holdout_bank.parent), str(tiny_data_config), "test", max_objects=1, num_views=96,
                       holdout_views=8)  # fmt: skip
    stamp = (holdout_bank / HOLDOUT_NPZ).stat().st_mtime_ns
    with pytest.raises(FolderInUseError, match=r"holdout\.npz: a held-out grid of 12 views.*holdout_views: 8"):
        make_banks(other, progress=False)
    assert (holdout_bank / HOLDOUT_NPZ).stat().st_mtime_ns == stamp  # nothing written
    with pytest.raises(ValueError, match="holdout_views must be a positive number of views"):
        BankConfig(str(holdout_bank.parent), str(tiny_data_config), holdout_views=0)


def test_evaluate_scores_the_holdout_grid_and_refuses_a_bank_without_one(holdout_bank, tiny_banks, tmp_path):
    from pun_lightning.app.evaluate import EvaluateConfig, evaluate

    settings = dict(methods=["uniform", "random"], seeds=[0], num_views=3, num_candidates=16, score_at=[3],
                    coverage_px=16, surface_samples=200, resume=True, holdout_views=12)  # fmt: skip
    evaluate(EvaluateConfig(out_dir=str(tmp_path / "eval"), banks=str(holdout_bank), **settings), progress=False)
    cells = sorted((tmp_path / "eval" / "cells").glob("*.json"))
    assert len(cells) == 2
    for cell in cells:
        record = json.loads(cell.read_text())
        assert record["settings"]["holdout_views"] == 12
        scores = record["scores"]["3"]
        for key in ("psnr_masked", "psnr_holdout", "psnr_holdout_masked"):
            assert np.isfinite(scores[key])
        assert scores["psnr_masked"] < scores["psnr"]  # the white background flatters the whole frame
        assert scores["psnr_holdout_masked"] < scores["psnr_holdout"]
    table = (tmp_path / "eval" / "table.md").read_text()
    assert "psnr_holdout" in table
    without = find_banks(tiny_banks)[0]  # a bank rendered without the grid: the run stops, naming the key
    with pytest.raises(BankError, match=r"holdout\.npz: this bank has no held-out evaluation grid.*holdout_views: 12"):
        evaluate(EvaluateConfig(out_dir=str(tmp_path / "none"), banks=str(without), **settings), progress=False)
