"""Fresh candidates at every step: a bank's object rendered on demand (``RenderedBankEnvironment``)."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from pun_lightning.app.blender_environment import RenderedBankEnvironment
from pun_lightning.avs.environment import BankEnvironment
from pun_lightning.avs.rollout import candidate_set
from pun_lightning.avs.selectors import AllEvalSelector
from pun_lightning.formats.banks import BankError, find_banks


def test_a_rendered_view_is_the_pixels_the_bank_holds_at_that_pose(tiny_banks):
    bank = BankEnvironment(find_banks(tiny_banks)[0])
    env = RenderedBankEnvironment(bank.bank.path)
    try:
        held = bank.bank.views[np.array([3, 40])]
        rendered = env.observe_poses(held.c2w)
        np.testing.assert_array_equal(rendered.image, held.image)  # UPNet's input, to the bit
        assert np.abs(rendered.rgba - held.rgba).max() <= 1 / 255 + 1e-6  # the bank stores 8 bits
        np.testing.assert_array_equal(env.eval_views().rgba, bank.eval_views().rgba)  # the bank's ground truth
        assert env.object_scale == bank.object_scale
        first, second = (candidate_set(env, 0, step, 64) for step in (0, 1))
        assert (first @ second.T).max() < 1 - 1e-9  # fresh directions at every step
        assert (first @ bank.bank.views.directions.T).max() < 1 - 1e-9  # none is a bank view
        assert env.max_views() > len(bank.bank.views)
        before = env.render_s  # all-eval is observed like any view: rendered at the evaluation poses
        observed = AllEvalSelector("all-eval").fixed_views(env)
        assert env.render_s > before and len(observed) == 40
        np.testing.assert_array_equal(observed.image, bank.eval_views().image)  # these banks: one sample count
        assert AllEvalSelector("all-eval").fixed_views(bank) is bank.bank.eval_views  # a bank's: its ground truth
    finally:
        env.close()


def test_evaluate_selects_from_fresh_candidates_and_refuses_a_bank_it_cannot_render(tiny_banks, tmp_path):
    from pun_lightning.app.evaluate import EvaluateConfig, evaluate

    source = find_banks(tiny_banks)[0]
    settings = dict(methods=["farthest"], seeds=[0], num_views=3, num_candidates=32, score_at=[3], coverage_px=16,
                    surface_samples=200, resume=True, candidates="rendered")  # fmt: skip
    evaluate(EvaluateConfig(out_dir=str(tmp_path / "eval"), banks=str(source), **settings), progress=False)
    (cell,) = (tmp_path / "eval" / "cells").glob("*.json")
    assert json.loads(cell.read_text())["settings"]["candidates"] == "rendered"
    (log,) = (tmp_path / "eval" / "logs").glob("*.json")
    log = json.loads(log.read_text())
    assert log["environment"]["kind"] == "rendered-bank"
    chosen = np.array([step["c2w"] for step in log["steps"]])[:, :3, 3]
    chosen /= np.linalg.norm(chosen, axis=1, keepdims=True)
    assert (chosen @ BankEnvironment(source).bank.views.directions.T).max() < 1 - 1e-9  # exact poses, not snapped
    moved = tmp_path / "moved" / source.name
    shutil.copytree(source, moved)
    meta = json.loads((moved / "bank.json").read_text())
    (moved / "bank.json").write_text(json.dumps({**meta, "data_config": str(tmp_path / "gone.yaml")}))
    with pytest.raises(BankError, match=r"bank\.json: data_config .*gone\.yaml' is not a file here"):
        RenderedBankEnvironment(moved)
    with pytest.raises(ValueError, match="candidates must be 'bank' or 'rendered', got 'fresh'"):
        EvaluateConfig(banks=str(source), **{**settings, "candidates": "fresh"})
