"""The reference code's baselines as its code runs them (``pun_lightning.avs.plans``): their draws
against hand-worked cases, their radius, the bank's view pool at radius 2, and a select-and-score on a
bank and on a mesh file at both radii."""

from __future__ import annotations

import dataclasses
import json
import shutil

import numpy as np
import pytest

from pun_lightning.avs.environment import BankEnvironment
from pun_lightning.avs.methods import get_method, observation_radius, parse_method
from pun_lightning.avs.plans import (
    fibonacci_reference,
    reference_random,
    tammes_continuous,
    tammes_discrete,
)
from pun_lightning.formats.banks import BankError, find_banks, load_bank, pool_file
from pun_lightning.geometry import canonical_anchors

REFERENCE = ("random-ref", "tammes-ref", "tammes-ref-continuous", "fibonacci-ref")


def test_random_ref_draws_with_replacement_from_the_48_healpix_directions():
    draws = [reference_random(20, np.random.default_rng(seed)) for seed in range(3000)]
    assert all(((d >= 0) & (d < 48)).all() and len(d) == 20 for d in draws)
    # with replacement: 48 (1 − (47/48)^20) = 16.49 distinct views of 20 on average, and repeats happen
    distinct = np.mean([len(set(d.tolist())) for d in draws])
    assert abs(distinct - 48 * (1 - (47 / 48) ** 20)) < 0.1, distinct
    assert sum(len(set(d.tolist())) < 20 for d in draws) > 0.95 * len(draws)
    np.testing.assert_array_equal(
        reference_random(20, np.random.default_rng(7)), reference_random(20, np.random.default_rng(7))
    )


def test_tammes_ref_starts_at_index_0_and_takes_the_farthest_direction_next():
    anchors = canonical_anchors(2)
    order = tammes_discrete(anchors, 20)
    assert order[0] == 0 and np.allclose(anchors[0], [0, 0, 1])
    assert order[1] == 46  # canonical anchor 46 is exactly the antipode of +Z (PROTOCOL §1)
    assert len(set(order)) == 20
    # by hand: each next index maximises the least angle to those before it, the lowest index on ties
    angles = np.arccos(np.clip(anchors @ anchors.T, -1, 1))
    for step in range(1, 20):
        least = angles[order[:step]].min(axis=0)
        assert least[order[step]] == least.max()
        assert order[step] == int(np.flatnonzero(least == least.max())[0])
    assert tammes_discrete(anchors, 3)[:3] == order[:3]  # a prefix of the greedy order is the smaller plan


def test_fibonacci_ref_has_point_0_at_plus_z_and_the_reference_spiral():
    points = fibonacci_reference(20)
    np.testing.assert_array_equal(points[0], [0.0, 0.0, 1.0])
    np.testing.assert_allclose(np.linalg.norm(points, axis=1), 1.0, atol=1e-12)
    # the unrotated spiral of generate_fibonacci_viewpoints: i + 0.5, φ = 2π(i + 0.5)/golden ratio
    i = np.arange(20) + 0.5
    theta, phi = np.arccos(1 - 2 * i / 20), 2 * np.pi * i / ((1 + 5**0.5) / 2)
    spiral = np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], axis=-1)
    np.testing.assert_allclose(points @ points.T, spiral @ spiral.T, atol=1e-12)  # a rotation of it
    assert np.degrees(np.arccos(spiral[0, 2])) == pytest.approx(np.degrees(np.arccos(1 - 1 / 20)))


def test_tammes_ref_continuous_is_the_reference_seed_42_repulsion():
    points = tammes_continuous(20)
    np.testing.assert_array_equal(points, tammes_continuous(20))  # fixed seed, whatever the run's seed
    start = np.random.RandomState(42).randn(20, 3)
    start /= np.linalg.norm(start, axis=1, keepdims=True)

    def least_angle(p):
        cos = np.clip(p @ p.T, -1, 1) - 3 * np.eye(len(p))
        return np.degrees(np.arccos(cos.max()))

    assert least_angle(points) > 40 > least_angle(start)  # spread by the repulsion (the optimum is 47.4°)
    np.testing.assert_allclose(tammes_continuous(20, steps=0), start)


def test_the_reference_methods_observe_at_radius_2_and_any_method_can_be_moved():
    for name in REFERENCE:
        assert get_method(name).radius_m == 2.0 and observation_radius(name) == 2.0
        assert observation_radius(f"{name}@r2.732") == 2.732
    assert get_method("fibonacci-ref").budgeted and get_method("tammes-ref-continuous").budgeted
    assert not get_method("tammes-ref").budgeted and not get_method("random-ref").budgeted
    assert observation_radius("uniform") is None and observation_radius("uniform@r2") == 2.0
    assert parse_method("pun:small+all@0.1@r2") == ("pun", {"filter": "small", "aggregation": "all", "threshold": 0.1})
    with pytest.raises(ValueError, match="<method>@r<radius>"):
        parse_method("uniform@2")


@pytest.fixture(scope="module")
def pooled_bank(tiny_banks, tiny_data_config, tmp_path_factory):
    """One tiny bank, and its view pool at radius 2 added by the bank command (only the pool is rendered)."""
    from data_gen.bank import BankConfig, make_banks

    folder = tmp_path_factory.mktemp("pooled")
    bank = find_banks(tiny_banks)[0]
    shutil.copytree(bank, folder / bank.name)
    before = (folder / bank.name / "bank.npz").read_bytes()
    config = BankConfig(str(folder), str(tiny_data_config), "test", max_objects=1, num_views=96, pool_radii=[2.0])
    assert make_banks(config, progress=False)["banks"] == [bank.name]
    assert (folder / bank.name / "bank.npz").read_bytes() == before  # the bank itself was kept
    pool = folder / bank.name / pool_file(2.0)
    stamp = pool.stat().st_mtime_ns
    make_banks(config, progress=False)  # a second run renders nothing
    assert pool.stat().st_mtime_ns == stamp
    return folder / bank.name


def test_the_bank_pool_holds_the_same_directions_at_radius_2(pooled_bank, tiny_banks):
    env = BankEnvironment(pooled_bank)
    bank = load_bank(pooled_bank)
    near = env.observe_at(canonical_anchors(2)[:5], 2.0)
    np.testing.assert_allclose(np.linalg.norm(near.c2w[:, :3, 3], axis=1), 2.0, atol=1e-6)
    far = env.observe(canonical_anchors(2)[:5])
    np.testing.assert_allclose(near.directions, far.directions, atol=1e-9)  # the same bank directions
    assert (near.rgba[..., 3] > 0.5).mean() > 1.5 * (far.rgba[..., 3] > 0.5).mean()  # nearer: larger in frame
    # a logged pose at radius 2 is observed again from the pool (replay)
    np.testing.assert_array_equal(env.observe_poses(near.c2w).rgba, near.rgba)
    mixed = env.observe_poses(np.concatenate([far.c2w[:2], near.c2w[2:]]))
    np.testing.assert_array_equal(mixed.rgba, np.concatenate([far.rgba[:2], near.rgba[2:]]))
    assert np.array_equal(bank.eval_views.c2w, env.eval_views().c2w)  # evaluation views stay at the bank's radius
    with pytest.raises(BankError, match=r"pool-r1\.500\.npz: this bank has no view pool at radius 1\.5.*pool_radii"):
        env.observe_at(canonical_anchors(2)[:1], 1.5)
    plain = BankEnvironment(find_banks(tiny_banks)[0])
    with pytest.raises(BankError, match="no view pool at radius 2"):
        plain.observe_at(canonical_anchors(2)[:1], 2.0)


@pytest.mark.slow  # 18 radiance-field fits
def test_the_reference_baselines_select_and_score_on_a_bank_at_both_radii(pooled_bank, tmp_path):
    from pun_lightning.app.evaluate import EvaluateConfig, evaluate

    methods = [*REFERENCE, *(f"{name}@r2.732" for name in REFERENCE), "uniform-budget"]
    config = EvaluateConfig(
        out_dir=str(tmp_path / "eval"),
        banks=str(pooled_bank),
        methods=methods,
        seeds=[0],
        num_views=4,
        num_candidates=16,
        score_at=[2, 4],
        coverage_px=32,
        surface_samples=500,
        backbone="radiance-field",
        resume=True,
        radiance_field={
            "resolution": 16,
            "coarse_resolution": 8,
            "iterations": 30,
            "rays_per_step": 256,
            "hull_resolution": 16,
        },
    )
    result = evaluate(config, progress=False)
    rows = {(row["method"], row["views"]): row for row in result["rows"]}
    assert set(rows) == {(method, k) for method in methods for k in (2, 4)}
    assert all(np.isfinite(row["psnr"]) and np.isfinite(row["psnr_distinct"]) for row in rows.values())
    logs = tmp_path / "eval" / "logs"
    for name in REFERENCE:
        near = json.loads(next(logs.glob(f"*__{name}__s0.json")).read_text())
        far = json.loads(next(logs.glob(f"*__{name}@r2.732__s0.json")).read_text())
        assert near["environment"]["observe_radius_m"] == 2.0 and "observe_radius_m" not in far["environment"]
        np.testing.assert_allclose([np.linalg.norm(np.asarray(s["c2w"])[:3, 3]) for s in near["steps"]], 2.0, atol=1e-6)
        np.testing.assert_allclose(
            [np.linalg.norm(np.asarray(s["c2w"])[:3, 3]) for s in far["steps"]], 2.732, atol=1e-6
        )
        np.testing.assert_allclose([s["requested"] for s in near["steps"]], [s["requested"] for s in far["steps"]])
    # the tammes-ref plan is the greedy order over the HEALPix directions: +Z first, its antipode second
    tammes = json.loads(next(logs.glob("*__tammes-ref__s0.json")).read_text())["steps"]
    np.testing.assert_allclose(
        [tammes[0]["requested"], tammes[1]["requested"]], canonical_anchors(2)[[0, 46]], atol=1e-12
    )
    # resume: a second run scores nothing again and gives the same rows
    again = evaluate(config, progress=False)
    assert again["rows"] == result["rows"]
    # a cell cut short (a kill while it was written elsewhere, a full disk) is moved aside and scored again
    cell = next((tmp_path / "eval" / "cells").glob("*__tammes-ref__s0.json"))
    cell.write_text('{"settings": ')
    third = evaluate(config, progress=False)
    assert cell.with_name(cell.name + ".corrupt").is_file() and json.loads(cell.read_text())["method"] == "tammes-ref"
    assert sorted(map(str, third["rows"])) == sorted(map(str, result["rows"]))
    with pytest.raises(ValueError, match=r"scored with other settings \(keys \['score_at'\] differ\)"):
        evaluate(dataclasses.replace(config, score_at=[4]), progress=False)
    # a cell of the field's earlier code (another revision: other numbers at the same settings) is refused
    record = json.loads(cell.read_text())
    record["settings"]["radiance_field_revision"] -= 1
    cell.write_text(json.dumps(record))
    with pytest.raises(ValueError, match=r"keys \['radiance_field_revision'\] differ"):
        evaluate(config, progress=False)


@pytest.mark.slow  # three Blender sessions
def test_the_reference_baselines_select_on_a_mesh_file_at_both_radii(tmp_path):
    from data_gen.objects.mesh import write_ply
    from data_gen.objects.procedural import make_object
    from pun_lightning.app.avs_cli import main
    from pun_lightning.avs.rollout import SelectionLog

    vertices, faces, _ = make_object("mug", 1).merged()
    mesh = write_ply(tmp_path / "mug" / "m1.ply", vertices, faces)
    for spec, radius in (("tammes-ref", 2.0), ("tammes-ref@r2.732", 2.732), ("random-ref", 2.0)):
        log_path = tmp_path / f"{spec}.json"
        assert (
            main(
                [
                    "select",
                    "--method",
                    spec,
                    "--object",
                    str(mesh),
                    "--num-views",
                    "3",
                    "--num-candidates",
                    "8",
                    "--render",
                    '{"resolution_px": 24, "samples": 2}',
                    "--log",
                    str(log_path),
                ]
            )
            == 0
        )
        log = SelectionLog.load(log_path)
        np.testing.assert_allclose(np.linalg.norm(log.c2w[:, :3, 3], axis=1), radius, atol=1e-9)
