"""Selectors, rollouts and logs, the select/evaluate commands and the rollout callback, on real banks."""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from pun_lightning.app.parts import load_model_umaps, make_oracle
from pun_lightning.avs.environment import BankEnvironment
from pun_lightning.avs.methods import SelectorParts, make_selector, parse_method
from pun_lightning.avs.policy import PolicyConfig
from pun_lightning.avs.rollout import SelectionLog, candidate_set, replay, rollout
from pun_lightning.avs.selectors import PUNSelector
from pun_lightning.formats.banks import BankError, find_banks, load_bank
from pun_lightning.geometry import angular_distance, view_anchors

pytestmark = pytest.mark.blender


@pytest.fixture(scope="module")
def env(tiny_banks):
    return BankEnvironment(find_banks(tiny_banks)[0])


class HotSpot:
    """UMaps (PSNR) that are low, i.e. uncertain, near one world direction and high elsewhere."""

    metric, num_anchors = "psnr", 48

    def __init__(self, hot):
        self.hot = hot / np.linalg.norm(hot)
        self.mapped = []  # how many views each call maps

    def __call__(self, views, env):
        self.mapped.append(len(views))
        anchors = view_anchors(views.directions, 2)  # (N, 48, 3)
        angle = np.arccos(np.clip(anchors @ self.hot, -1, 1))
        return torch.as_tensor(20.0 + 10.0 * angle / np.pi)


def test_pun_on_a_synthetic_hot_spot_picks_views_there(env):
    hot = np.array([0.3, -0.5, 0.8])
    selector = PUNSelector("pun", HotSpot(hot), PolicyConfig())
    log, views = rollout(env, selector, num_views=3, seed=0, num_candidates=64)
    chosen = views.directions[1]
    others = candidate_set(env, 0, 1, 64)
    assert np.degrees(angular_distance(chosen[None], (hot / np.linalg.norm(hot))[None]))[0, 0] < 30
    # it is the candidate closest to the hot spot up to interpolation: far closer than the typical candidate
    assert (
        angular_distance(chosen[None], hot[None] / np.linalg.norm(hot))[0, 0]
        < np.median(angular_distance(others, hot[None] / np.linalg.norm(hot))[:, 0]) / 3
    )
    assert log.steps[1]["kept"] > 0 and not log.steps[1]["fallback"]
    # UMaps are made when a choice needs them: 3 views take 2 maps, one per choice; the last is never mapped
    assert selector.source.mapped == [1, 1]


def test_methods_share_the_first_view_and_candidates_and_logs_replay(env, tmp_path):
    firsts = {}
    for spec in ("random", "uniform", "farthest", "pun-oracle"):
        selector = make_selector(spec, oracle=make_oracle("psnr", 2))
        log, views = rollout(env, selector, num_views=4, seed=3, num_candidates=32)
        firsts[spec] = views.c2w[0]
        assert len(views) == 4 and len(log.steps) == 4
        path = log.save(tmp_path / f"{spec}.json")
        again = SelectionLog.load(path)
        np.testing.assert_array_equal(replay(again, env).c2w, views.c2w)
        assert json.loads(path.read_text())["seed"] == 3
    for pose in firsts.values():
        np.testing.assert_array_equal(pose, firsts["random"])
    log, views = rollout(env, make_selector("all-eval"), num_views=20, seed=0)
    assert len(views) == 40


def test_each_object_draws_its_own_candidates(tiny_banks):
    first, second = (BankEnvironment(path) for path in find_banks(tiny_banks)[:2])
    np.testing.assert_array_equal(first.bank.views.directions, second.bank.views.directions)  # the same bank poses
    np.testing.assert_array_equal(candidate_set(first, 0, 3, 32), candidate_set(first, 0, 3, 32))
    assert not np.array_equal(candidate_set(first, 0, 3, 32), candidate_set(second, 0, 3, 32))
    # so random chooses different views on different objects with the same seed (it once chose the same)
    chosen = [rollout(env, make_selector("random"), 4, 0, 32)[1].directions for env in (first, second)]
    assert not np.array_equal(*chosen)


def test_uniform_prefixes_are_spread_and_farthest_maximises_the_minimum_angle(env):
    _, views = rollout(env, make_selector("uniform"), num_views=12, seed=0, num_candidates=32)
    angles = np.degrees(angular_distance(views.directions[:4], views.directions[:4]))
    assert angles[~np.eye(4, dtype=bool)].min() > 60  # the first 4 of 12 Fibonacci points, farthest-first
    _, far = rollout(env, make_selector("farthest"), num_views=2, seed=0, num_candidates=32)
    candidates = candidate_set(env, 0, 1, 32)
    best = angular_distance(candidates, far.directions[:1]).max()
    assert angular_distance(far.directions[1:2], far.directions[:1])[0, 0] == pytest.approx(best, abs=1e-9)


def test_view_and_candidate_counts_are_bounded(env, tiny_banks, tmp_path):
    from pun_lightning.app.avs_cli import main

    with pytest.raises(ValueError, match=r"num_views must be in 1\.\.96 .*got 97"):
        rollout(env, make_selector("random"), num_views=97)
    with pytest.raises(ValueError, match="num_candidates must be at least 1, got 0"):
        rollout(env, make_selector("random"), num_views=3, num_candidates=0)
    with pytest.raises(SystemExit, match=r"select: .*num_views must be in 1\.\.96"):
        main(["select", "--object", str(find_banks(tiny_banks)[0]), "--method", "random", "--num-views", "200",
              "--score", "false"])  # fmt: skip
    garbage = tmp_path / "garbage.ckpt"
    garbage.write_bytes(b"not a checkpoint")
    with pytest.raises(SystemExit, match=r"garbage\.ckpt: not a readable checkpoint"):
        main(["select", "--ckpt", str(garbage), "--object", str(find_banks(tiny_banks)[0])])


def test_the_polar_uniform_sampler_draws_distinct_bank_views_denser_at_the_poles(tiny_banks):
    area, polar = (BankEnvironment(find_banks(tiny_banks)[0], sampler) for sampler in ("area_uniform", "polar_uniform"))
    near_pole = {}
    for name, bank_env in (("area", area), ("polar", polar)):
        draws = [bank_env.candidates(48, np.random.default_rng(seed)) for seed in range(20)]
        for chosen in draws:
            assert len(np.unique(chosen, axis=0)) == 48  # distinct bank views
            assert np.all(np.isclose(np.abs(chosen @ bank_env._directions.T).max(axis=1), 1.0))
        near_pole[name] = np.mean([np.mean(np.abs(chosen[:, 2]) > np.cos(np.radians(30))) for chosen in draws])
    # Uniform in θ puts 1/3 of the draws within 30° of a pole; uniform in area, 13 %.
    assert near_pole["polar"] > near_pole["area"] + 0.08
    assert area.describe()["sampler"] == "area_uniform" and polar.describe()["sampler"] == "polar_uniform"
    with pytest.raises(ValueError, match="sampler: unknown 'gaussian'"):
        BankEnvironment(find_banks(tiny_banks)[0], "gaussian")


def test_banks_made_with_other_settings_are_not_reused(tiny_data_config, tiny_banks):
    from data_gen.bank import BankConfig, make_banks
    from data_gen.shards import FolderInUseError

    other = BankConfig(str(tiny_banks), str(tiny_data_config), "test", max_objects=2, num_views=48)
    with pytest.raises(FolderInUseError, match=r"a bank made with other settings \(keys \['sampler'\] differ\)"):
        make_banks(other, progress=False)
    smaller = tiny_data_config.with_name("scale1.yaml")  # the same objects at objects.scale 1
    data = yaml.safe_load(tiny_data_config.read_text())
    smaller.write_text(yaml.safe_dump({**data, "objects": {**data["objects"], "scale": 1.0}}))
    at_scale_1 = BankConfig(str(tiny_banks), str(smaller), "test", max_objects=2, num_views=96)
    with pytest.raises(FolderInUseError, match=r"\(keys \['object_scale'\] differ\)"):
        make_banks(at_scale_1, progress=False)
    assert len(find_banks(tiny_banks)) == 2  # nothing was removed


def test_method_names_and_bank_errors(tiny_banks, tmp_path):
    assert parse_method("pun:small+all@0.2") == ("pun", {"filter": "small", "aggregation": "all", "threshold": 0.2})
    for bad in ("pun:unknown", "best", "random:small+all"):
        with pytest.raises(ValueError, match="method"):
            parse_method(bad)
    with pytest.raises(ValueError, match="unknown filter"):
        make_selector("pun-oracle:smal+all", oracle=make_oracle())
    broken = tmp_path / "broken"
    broken.mkdir()
    source = find_banks(tiny_banks)[0]
    (broken / "bank.json").write_text((source / "bank.json").read_text())
    (broken / "bank.npz").write_bytes((source / "bank.npz").read_bytes()[:1000])
    with pytest.raises(BankError, match=r"bank\.npz"):
        load_bank(broken)
    old = tmp_path / "version1"  # a bank from before banks stored UPNet's image: refused with the fix
    old.mkdir()
    (old / "bank.json").write_text(json.dumps({**json.loads((source / "bank.json").read_text()), "format_version": 1}))
    (old / "bank.npz").write_bytes((source / "bank.npz").read_bytes())
    with pytest.raises(BankError, match=r"format_version 1, expected 2; remove the folder and rebuild"):
        load_bank(old)
    with pytest.raises(BankError, match="no view banks"):
        find_banks(tmp_path / "nothing")


def test_rollout_callback_logs_selection_scores_during_a_fit(tiny_checkpoint):
    _, callback = tiny_checkpoint
    metrics = callback.last_metrics
    for spec in ("pun", "uniform", "random"):
        assert 0 < metrics[f"avs/{spec}/vis@5"] <= 1 and metrics[f"avs/{spec}/psnr@5"] > 5
    assert "avs/pun/psnr_gap_uniform@5" in metrics
    assert metrics["avs/seconds"] > 0  # measured and logged; speed is a benchmark, never a test
    # the second call reused the model-free selections of the first (1 object × uniform, random), not pun's;
    # they are what selecting and scoring again gives
    assert callback.last_reused == 2 and {spec for _, spec in callback._model_free} == {"uniform", "random"}
    ((env, scorer),) = callback._prepare()
    again = callback._select_and_score(env, scorer, "random", SelectorParts())
    directions, scores = callback._model_free[env.name, "random"]
    np.testing.assert_array_equal(again[0], directions)
    assert again[1] == scores


def test_fused_cpu_inference_matches_eager_and_selects_the_same_views(tiny_checkpoint, env):
    from pun_lightning.avs.selectors import ModelUMaps

    checkpoint, _ = tiny_checkpoint
    eager = load_model_umaps(checkpoint)
    fused = load_model_umaps(checkpoint, fuse_cpu=True)
    views = env.eval_views()[np.arange(3)]
    expected = eager(views, env)
    torch.testing.assert_close(fused(views, env), expected, rtol=1e-4, atol=1e-4)
    torch.testing.assert_close(fused(views[np.arange(1)], env), expected[:1], rtol=1e-4, atol=1e-4)  # a second shape
    assert set(fused._fused) == {(3, 3, 32, 32), (1, 3, 32, 32)}
    logs = [rollout(env, PUNSelector("pun", umaps, PolicyConfig()), 5, 0, 32)[0] for umaps in (eager, fused)]
    np.testing.assert_array_equal(logs[0].c2w, logs[1].c2w)
    with pytest.raises(ValueError, match="fuse_cpu=True needs the model on the CPU, it is on meta"):
        ModelUMaps(eager.model.to("meta"), eager.transform, fuse_cpu=True)


def evaluate_args(checkpoint: str, banks: Path, out_dir: Path) -> list[str]:
    """The small evaluate run that the command tests share: three methods and all-eval, 4 views, two prefixes."""
    return ["evaluate", "--ckpt", checkpoint, "--banks", str(banks), "--methods", "[pun,random,uniform,all-eval]",
            "--seeds", "[0]", "--num_views", "4", "--num_candidates", "32", "--score_at", "[2,4]",
            "--coverage_px", "64", "--out_dir", str(out_dir)]  # fmt: skip


def test_select_and_evaluate_commands(tiny_checkpoint, tiny_banks, tmp_path):
    from pun_lightning.app.avs_cli import main
    from pun_lightning.geometry import read_transforms

    checkpoint, _ = tiny_checkpoint
    bank = find_banks(tiny_banks)[0]
    export = tmp_path / "nerf"
    assert main(["select", "--ckpt", checkpoint, "--object", str(bank), "--num-views", "4", "--num-candidates", "32",
                 "--export", str(export)]) == 0  # fmt: skip
    cameras = read_transforms(export / "transforms.json")
    assert len(cameras) == 4 and all((export / path).is_file() for path in cameras.file_paths)
    assert len(read_transforms(export / "eval" / "transforms.json")) == 40
    out = tmp_path / "eval"
    assert main(evaluate_args(checkpoint, tiny_banks, out)) == 0
    table = (out / "table.md").read_text()
    assert "| pun | 4 |" in table and "| all-eval | 40 |" in table
    rows = (out / "scores.csv").read_text().splitlines()
    assert len(rows) == 1 + 2 * (3 * 2 + 1)  # 2 objects × (3 methods × 2 prefixes + all-eval once)
    assert (out / "metric_vs_views.png").stat().st_size > 0 and "peak RAM" in (out / "timing.md").read_text()
    wins = (out / "wins.md").read_text()
    assert "| pun | random | " in wins and "psnr Δ [95 % CI]" in wins
    assert "psnr_pooled ↑" in table and "PSNR of the MSE pooled over the 40 views" in table
    assert "lpips, lpips_alex left out: no local weights" in table
    mse_model = torch.load(checkpoint, weights_only=True)  # pun-oracle maps the checkpoint's metric, not PSNR
    mse_model["hyper_parameters"]["metric"] = "mse"
    torch.save(mse_model, tmp_path / "mse.ckpt")
    oracle_log = tmp_path / "oracle.json"
    assert main(["select", "--ckpt", str(tmp_path / "mse.ckpt"), "--object", str(bank), "--method", "pun-oracle",
                 "--num-views", "2", "--num-candidates", "8", "--score", "false", "--log", str(oracle_log),
                 "--sampler", "polar_uniform"]) == 0  # fmt: skip
    oracle = SelectionLog.load(oracle_log)
    assert oracle.policy["metric"] == "mse" and oracle.environment["sampler"] == "polar_uniform"


@pytest.mark.slow  # evaluates twice: selecting, then scoring the logs alone
def test_scoring_the_logs_again_without_selecting_gives_the_same_scores(tiny_checkpoint, tiny_banks, tmp_path):
    from pun_lightning.app.avs_cli import main

    checkpoint, _ = tiny_checkpoint
    out, again = tmp_path / "eval", tmp_path / "again"
    assert main(evaluate_args(checkpoint, tiny_banks, out)) == 0
    assert main([*evaluate_args(checkpoint, tiny_banks, again), "--logs", str(out / "logs")]) == 0
    assert (again / "scores.csv").read_text() == (out / "scores.csv").read_text()


def test_evaluate_refuses_an_object_the_model_was_trained_on(tiny_checkpoint, tiny_banks, tmp_path, capsys):
    from pun_lightning.app.avs_cli import main

    checkpoint, _ = tiny_checkpoint
    state = torch.load(checkpoint, weights_only=True)
    evaluated = json.loads((find_banks(tiny_banks)[1] / "bank.json").read_text())["object"]["name"]
    manifest = json.loads((Path(state["datamodule_hyper_parameters"]["root"]) / "manifest.json").read_text())
    manifest["splits"]["train"]["objects"].append(evaluated)  # a dataset whose train split has that object
    trained_on = tmp_path / "dataset"
    trained_on.mkdir()
    (trained_on / "manifest.json").write_text(json.dumps(manifest))
    state["datamodule_hyper_parameters"]["root"] = str(trained_on)
    torch.save(state, tmp_path / "leaky.ckpt")
    args = ["evaluate", "--ckpt", str(tmp_path / "leaky.ckpt"), "--banks", str(tiny_banks), "--methods", "[pun]",
            "--seeds", "[0]", "--num_views", "2", "--num_candidates", "8", "--score_at", "[2]", "--coverage_px", "32",
            "--out_dir", str(tmp_path / "eval")]  # fmt: skip
    with pytest.raises(SystemExit, match=rf"{evaluated} is a training object of .*leaky\.ckpt \(the train split of "
                                         rf".*dataset/manifest\.json\)"):  # fmt: skip
        main(args)
    # a model whose dataset is not on this machine is evaluated, and the run says that nothing was checked
    state["datamodule_hyper_parameters"]["root"] = str(tmp_path / "elsewhere")
    torch.save(state, tmp_path / "leaky.ckpt")
    assert main([*args[:-1], str(tmp_path / "eval2")]) == 0
    assert "elsewhere that" in capsys.readouterr().out and (tmp_path / "eval2" / "scores.csv").is_file()


@pytest.mark.slow  # renders a bank and runs evaluate
def test_evaluate_completes_an_interrupted_bank_folder_before_scoring(tiny_banks, tiny_data_config, tmp_path):
    """A bank run stopped half-way leaves some banks: evaluate renders the missing ones (it used to
    score only those that existed) and keeps the others."""
    import shutil

    from pun_lightning.app.avs_cli import main

    banks = tmp_path / "banks"
    shutil.copytree(tiny_banks, banks)
    kept, removed = find_banks(banks)
    shutil.rmtree(removed)
    kept_bytes = (kept / "bank.npz").read_bytes()
    config = tmp_path / "bank.yaml"
    config.write_text(yaml.safe_dump({"out_dir": "unused", "data_config": str(tiny_data_config), "split": "test",
                                      "max_objects": 2, "num_views": 96}))  # fmt: skip
    out = tmp_path / "eval"
    assert main(["evaluate", "--banks", str(banks), "--bank_config", str(config), "--methods", "[random]",
                 "--seeds", "[0]", "--num_views", "2", "--num_candidates", "8", "--score_at", "[2]",
                 "--coverage_px", "64", "--out_dir", str(out)]) == 0  # fmt: skip
    assert [path.name for path in find_banks(banks)] == [kept.name, removed.name]
    assert (kept / "bank.npz").read_bytes() == kept_bytes  # the complete bank was kept, not rendered again
    objects = {line.split(",")[0] for line in (out / "scores.csv").read_text().splitlines()[1:]}
    assert len(objects) == 2


def test_select_on_a_mesh_file_renders_exact_poses_on_demand(tmp_path):
    from data_gen.objects.mesh import write_ply
    from data_gen.objects.procedural import make_object
    from pun_lightning.app.avs_cli import main

    vertices, faces, _ = make_object("bottle", 0).merged()
    mesh = write_ply(tmp_path / "bottle" / "b0.ply", vertices, faces)
    log_path = tmp_path / "log.json"
    args = ["select", "--method", "farthest", "--object", str(mesh), "--num-views", "3", "--num-candidates", "16",
            "--render", '{"resolution_px": 24, "samples": 2}', "--log", str(log_path)]  # fmt: skip
    assert main(args) == 0
    log = SelectionLog.load(log_path)
    assert log.environment["kind"] == "blender" and len(log.steps) == 3
    for step in log.steps:  # on demand, the observed pose is the requested direction exactly
        position = np.asarray(step["c2w"])[:3, 3]
        np.testing.assert_allclose(position / np.linalg.norm(position), step["requested"], atol=1e-9)


@pytest.mark.slow  # trains a radiance field after every view
def test_nvf_selects_on_a_mesh_file(tmp_path):
    from data_gen.objects.mesh import write_ply
    from data_gen.objects.procedural import make_object
    from pun_lightning.app.avs_cli import main
    from pun_lightning.avs.retraining import NVFConfig, nvf_entropy_floor

    vertices, faces, _ = make_object("bottle", 0).merged()
    mesh = write_ply(tmp_path / "bottle" / "b0.ply", vertices, faces)
    log_path = tmp_path / "log.json"
    field = {
        "resolution": 32,
        "hull_resolution": 32,
        "coarse_resolution": 16,
        "iterations": 150,
        "iterations_per_view": 20,
        "rays_per_step": 1024,
    }
    args = [
        "select",
        "--method",
        "nvf",
        "--object",
        str(mesh),
        "--num-views",
        "4",
        "--num-candidates",
        "16",
        "--render",
        '{"resolution_px": 32, "samples": 2}',
        "--radiance_field",
        json.dumps(field),
        "--log",
        str(log_path),
    ]
    assert main(args) == 0
    log = SelectionLog.load(log_path)
    assert log.environment["kind"] == "blender" and len(log.steps) == 4
    assert [step["field_steps"] for step in log.steps[1:]] == [150, 170, 190]
    assert all(step["score"] > nvf_entropy_floor(NVFConfig()) for step in log.steps[1:])
    assert log.timings["retrain_s"] > 0


def test_evaluate_records_a_broken_mesh_goes_on_and_exits_non_zero(tmp_path):
    from data_gen.objects.mesh import write_ply
    from data_gen.objects.procedural import make_object
    from pun_lightning.app.avs_cli import main

    vertices, faces, _ = make_object("bottle", 0).merged()
    good = write_ply(tmp_path / "bottle" / "b0.ply", vertices, faces)
    broken = tmp_path / "bottle" / "broken.ply"
    broken.write_bytes(b"ply\nformat nonsense\n")
    out = tmp_path / "eval"
    status = main(["evaluate", "--objects", json.dumps([str(broken), str(good)]), "--methods", '["random"]',
                   "--seeds", "[0]", "--num_views", "3", "--num_candidates", "8", "--score_at", "[3]",
                   "--render", '{"resolution_px": 24, "samples": 2}', "--coverage_px", "64",
                   "--surface_samples", "500", "--out_dir", str(out)])  # fmt: skip
    assert status == 1
    failures = json.loads((out / "failures.json").read_text())
    assert [failure["object"] for failure in failures] == [str(broken)] and "broken.ply" in failures[0]["reason"]
    assert "1 objects or cells failed and are not in the table" in (out / "table.md").read_text()
    assert "b0" in (out / "scores.csv").read_text()  # the good mesh was scored


@pytest.mark.slow  # trains radiance fields: the retraining baseline and the scoring
def test_evaluate_with_the_radiance_field_backbone_and_the_wd_baseline(tiny_checkpoint, tiny_banks, tmp_path,
                                                                        capsys):  # fmt: skip
    import json

    from pun_lightning.app.avs_cli import main

    checkpoint, _ = tiny_checkpoint
    out = tmp_path / "eval"
    field = {"resolution": 16, "coarse_resolution": 8, "iterations": 40, "iterations_per_view": 4,
             "rays_per_step": 512, "hull_resolution": 16}  # fmt: skip
    args = ["evaluate", "--ckpt", checkpoint, "--banks", str(tiny_banks), "--methods", "[pun,random,wd,all-eval]",
            "--seeds", "[0]", "--num_views", "3", "--num_candidates", "8", "--score_at", "[3]", "--max_objects", "1",
            "--coverage_px", "32", "--backbone", "radiance-field", "--radiance_field", json.dumps(field),
            "--out_dir", str(out)]  # fmt: skip
    assert main(args) == 0
    assert "reconstruction: a radiance field trained from scratch" in (out / "table.md").read_text()
    timing = (out / "timing.md").read_text()
    wd_row = next(line for line in timing.splitlines() if line.startswith("| wd |"))
    assert float(wd_row.split("|")[5]) > 0  # retrain s
    assert "× faster than wd" in timing
    assert "| pun | all-eval |" in (out / "wins.md").read_text()
    with pytest.raises(SystemExit):  # the typed radiance_field settings refuse the key when the config is read
        main([*args[:-1], str(tmp_path / "bad"), "--radiance_field", '{"iteration": 3}'])
    assert "does not accept option 'radiance_field.iteration'" in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()  # refused before anything is written
    # A field that cannot be trained fails its cells, by name, and the run goes on to the next object.
    broken = tmp_path / "broken"
    bad_field = json.dumps(field)[:-1] + ', "lr": .inf}'  # YAML's infinity: the loss becomes NaN at step 2
    assert main([*args[:-2], "--max_objects", "2", "--methods", "[random]", "--radiance_field", bad_field,
                 "--out_dir", str(broken)]) == 1  # fmt: skip
    failed = json.loads((broken / "failures.json").read_text())
    assert len(failed) == 2 and {entry["method"] for entry in failed} == {"random"}
    assert all("the loss is" in entry["reason"] for entry in failed)
    assert "2 objects or cells failed" in (broken / "table.md").read_text()


@pytest.mark.slow  # two suites of evaluate runs
def test_evaluate_suites_run_each_object_set_and_gather_the_protocol_table(tiny_banks, tmp_path):
    """The paper's protocol from one command: two named object sets (NUM-inst / NUM-cat), each in its
    own folder, a method capped to fewer objects, and protocol.md with the paper's PSNR beside ours."""
    from pun_lightning.app.avs_cli import main
    from pun_lightning.app.evaluate import EvaluateConfig

    out = tmp_path / "protocol"
    suites = {"num-inst": {"banks": str(tiny_banks), "max_objects": 2}, "num-cat": {"banks": str(tiny_banks),
                                                                                    "max_objects": 1}}  # fmt: skip
    args = ["evaluate", "--methods", "[random,uniform,all-eval]", "--seeds", "[0]", "--num_views", "3",
            "--num_candidates", "8", "--score_at", "[3]", "--coverage_px", "32", "--surface_samples", "500",
            "--max_objects_per_method", '{"uniform": 1}', "--suites", json.dumps(suites),
            "--out_dir", str(out)]  # fmt: skip
    assert main(args) == 0
    for name, objects in (("num-inst", 2), ("num-cat", 1)):
        rows = (out / name / "scores.csv").read_text().splitlines()[1:]
        names = [bank.name.replace("__", "/") for bank in find_banks(tiny_banks)][:objects]
        assert {row.split(",")[0] for row in rows if ",random," in row} == set(names)
        assert len([row for row in rows if ",uniform," in row]) == 1  # capped to its first object
    table = (out / "num-inst" / "table.md").read_text()
    assert "On fewer objects (max_objects_per_method): uniform on 1" in table
    protocol = (out / "protocol.md").read_text()
    assert "## num-inst: 2 objects" in protocol and "## num-cat: 1 objects" in protocol
    assert "| uniform | 3 | 1 | " in protocol and "| 31.14 |" in protocol  # the paper's NUM-inst uniform PSNR
    assert "| random | 3 | 2 | " in protocol and "| random | uniform |" in protocol
    # bad suites are refused before anything runs, naming the suite and key
    with pytest.raises(ValueError, match=r"suites: num-cat: unknown key\(s\) \['methods'\]"):
        EvaluateConfig(methods=["random"], suites={"num-cat": {"banks": str(tiny_banks), "methods": ["pun"]}})


def test_a_scored_only_report_gathers_the_finished_cells_and_counts_the_rest(tiny_banks, tmp_path):
    """A protocol that takes several sittings reports what finished: ``scored_only`` writes the reports
    and protocol.md from the cells already scored, scores nothing, and counts the cells still to run."""
    from pun_lightning.app.evaluate import EvaluateConfig, evaluate

    suites = {"num-inst": {"banks": str(tiny_banks), "max_objects": 2}}
    config = EvaluateConfig(methods=["random"], seeds=[0], num_views=3, num_candidates=8, score_at=[3],
                            coverage_px=32, surface_samples=500, suites=suites, out_dir=str(tmp_path / "p"),
                            resume=True)  # fmt: skip
    first = evaluate(config, progress=False)
    cells = sorted((tmp_path / "p" / "num-inst" / "cells").iterdir())
    # each cell says where it was scored (not a setting: resume does not compare it)
    host = json.loads(cells[0].read_text())["host"]
    assert host["torch"] == torch.__version__ and host["cpu_capability"] == torch.backends.cpu.get_cpu_capability()
    record = json.loads(cells[0].read_text())
    cells[0].write_text(json.dumps({**record, "host": {**host, "cpu_capability": "AVX512"}}))  # another machine's
    report = evaluate(dataclasses.replace(config, methods=["random", "uniform"], seeds=[0, 1], scored_only=True),
                      progress=False)  # fmt: skip
    assert report["rows"] == first["rows"]  # the finished cells, and nothing scored
    assert sorted((tmp_path / "p" / "num-inst" / "cells").iterdir()) == cells
    assert {(c["method"], c["seed"]) for c in report["pending"]} == {("uniform", 0), ("uniform", 1), ("random", 1)}
    assert len(report["pending"]) == 6 and {c["suite"] for c in report["pending"]} == {"num-inst"}
    protocol = (tmp_path / "p" / "protocol.md").read_text()
    assert (
        "**6 cells not scored yet**" in protocol and "uniform 4 (2 objects), random 2 (2 objects); about " in protocol
    )
    assert (
        "CPU-hours at the mean time of each method's finished cells here, and 4 cells of methods with none" in protocol
    )
    assert "**6 cells not scored yet** (scored_only)" in (tmp_path / "p" / "num-inst" / "table.md").read_text()
    with pytest.raises(ValueError, match="scored_only: true reports the cells that resume keeps; set resume: true"):
        dataclasses.replace(config, resume=False, scored_only=True)


def test_a_per_method_key_may_name_a_method_the_run_leaves_out_but_not_a_name_that_is_no_method(tmp_path):
    """``--methods`` runs a few of a config's methods with its per-method keys (those of the others are
    unused); a key naming no method is refused, naming the key and the name."""
    from pun_lightning.app.evaluate import EvaluateConfig

    subset = EvaluateConfig(methods=["random"], banks=str(tmp_path), max_objects_per_method={"wd": 1},
                            seeds_per_method={"tammes-ref": [0]}, score_at_per_method={"all-eval": [40]})  # fmt: skip
    assert subset.method_seeds("random") == [0, 1, 2]
    assert subset.cell_settings("random")["score_at"] == subset.score_at
    for key, value in (("max_objects_per_method", 1), ("seeds_per_method", [0]), ("score_at_per_method", [5])):
        with pytest.raises(ValueError, match=f"{key}: method 'wdd': expected one of"):
            EvaluateConfig(methods=["random"], banks=str(tmp_path), **{key: {"wdd": value}})
    with pytest.raises(ValueError, match=r"max_objects_per_method: wd: 0 is not a positive object count"):
        EvaluateConfig(methods=["random"], banks=str(tmp_path), max_objects_per_method={"wd": 0})


def test_a_few_objects_span_the_categories_whatever_the_folder_holds():
    from pun_lightning.formats.banks import across_categories

    names = ["chair__proc-0001", "car__proc-0006", "car__proc-0000", "chair__proc-0000", "car__proc-0001"]
    assert across_categories(names)[:3] == ["car__proc-0000", "chair__proc-0000", "car__proc-0001"]
    assert across_categories(["mug/proc-0002", "airplane/proc-0003"]) == ["airplane/proc-0003", "mug/proc-0002"]
    assert sorted(across_categories(names)) == sorted(names) and across_categories([]) == []


def test_the_num_light_and_num_cam_dist_banks_change_only_the_light_and_the_camera_distance(
    tiny_data_config, tiny_banks, tmp_path
):
    """The paper's test variants of one bank: the same object and poses' directions, another light or radius."""
    from data_gen.bank import BankConfig, make_banks
    from data_gen.shards import FolderInUseError

    default = load_bank(find_banks(tiny_banks)[0])
    variants = {}
    for name, change in {"light": {"lighting": "num_light"}, "near": {"radius_m": 1.8213}}.items():
        config = BankConfig(str(tmp_path / name), str(tiny_data_config), "test", max_objects=1, num_views=96, **change)
        assert make_banks(config, progress=False)["banks"] == [default.path.name]
        variants[name] = load_bank(find_banks(tmp_path / name)[0])
    light, near = variants["light"], variants["near"]
    assert light.meta["render"]["lighting"] == "num_light" and light.meta["radius_m"] == default.meta["radius_m"]
    assert near.meta["radius_m"] == 1.8213 and near.meta["render"] == default.meta["render"]
    assert BankEnvironment(near.path).radius_m == 1.8213
    for bank in (light, near):
        assert bank.name == default.name and np.array_equal(bank.vertices, default.vertices)
    # The same directions from the centre; the near cameras at 1.8213.
    np.testing.assert_allclose(light.views.c2w, default.views.c2w)
    np.testing.assert_allclose(np.linalg.norm(near.eval_views.c2w[:, :3, 3], axis=1), 1.8213, rtol=1e-6)
    np.testing.assert_allclose(near.eval_views.c2w[:, :3, :3], default.eval_views.c2w[:, :3, :3], atol=1e-9)
    # The point light brightens the object; the near camera makes it cover more of the frame (1.5² ≈ 2.25×,
    # less where it leaves the frame).
    on_object = default.eval_views.rgba[..., 3] > 0.5
    assert light.eval_views.rgba[..., :3][on_object].mean() > default.eval_views.rgba[..., :3][on_object].mean() + 0.02
    coverage = (near.eval_views.rgba[..., 3] > 0.5).mean() / on_object.mean()
    assert 1.5 < coverage < 2.4, coverage
    # A variant is not written over the default bank, and bad values are refused by key.
    with pytest.raises(FolderInUseError, match=r"\(keys \['render'\] differ\)"):
        make_banks(BankConfig(str(tiny_banks), str(tiny_data_config), "test", max_objects=1, num_views=96,
                              lighting="num_light"), progress=False)  # fmt: skip
    with pytest.raises(ValueError, match="lighting: unknown preset 'neon'"):
        BankConfig(str(tmp_path), str(tiny_data_config), lighting="neon")
    with pytest.raises(ValueError, match="radius_m must be a positive distance or null, got -1"):
        BankConfig(str(tmp_path), str(tiny_data_config), radius_m=-1)


def test_an_incomplete_bank_is_named_not_skipped_and_not_rendered_again(tiny_banks, tiny_data_config, tmp_path):
    """A bank folder without its bank.npz: with no bank_config, evaluate left it out silently (exit 0, no
    failures.json); with one, the bank run rendered it again and failed at the rename, leaving a .tmp
    folder, on every rerun."""
    import shutil

    from data_gen.bank import BankConfig, make_banks
    from pun_lightning.app.avs_cli import main

    banks = tmp_path / "banks"
    shutil.copytree(tiny_banks, banks)
    cut = find_banks(banks)[1]
    (cut / "bank.npz").unlink()
    out = tmp_path / "eval"
    args = ["evaluate", "--banks", str(banks), "--methods", "[random]", "--seeds", "[0]", "--num_views", "2",
            "--num_candidates", "8", "--score_at", "[2]", "--coverage_px", "32", "--surface_samples", "500",
            "--out_dir", str(out)]  # fmt: skip
    assert main(args) == 1
    (failure,) = json.loads((out / "failures.json").read_text())
    assert failure["object"] == str(cut) and "bank.json without bank.npz" in failure["reason"]
    assert "1 objects or cells failed" in (out / "table.md").read_text()
    config = BankConfig(str(banks), str(tiny_data_config), "test", max_objects=2, num_views=96)
    for _ in range(2):  # the same answer on a rerun, and nothing rendered
        index = make_banks(config, progress=False)
        assert len(index["banks"]) == 1 and len(index["failures"]) == 1
        assert "incomplete view bank" in index["failures"][0]["reason"]
        assert not list(banks.glob("*.tmp"))
    make_banks(config, progress=False, overwrite=True)  # --overwrite renders it again
    assert len(find_banks(banks)) == 2


def test_select_export_replaces_an_earlier_export_whole_and_refuses_other_folders(tiny_banks, tmp_path):
    """A 4-view export into the folder of a 6-view one left 2 stale images from the earlier run."""
    from pun_lightning.app.avs_cli import main
    from pun_lightning.geometry import read_transforms

    bank = str(find_banks(tiny_banks)[0])
    export = tmp_path / "nerf"
    base = ["select", "--object", bank, "--method", "random", "--num-candidates", "16", "--score", "false",
            "--export", str(export)]  # fmt: skip
    assert main([*base, "--num-views", "6"]) == 0
    assert main([*base, "--num-views", "4"]) == 0
    assert sorted(path.name for path in (export / "images").iterdir()) == [f"{i:04d}.png" for i in range(4)]
    assert len(read_transforms(export / "transforms.json")) == 4
    assert len(list((export / "eval" / "images").iterdir())) == 40
    other = tmp_path / "photos"
    other.mkdir()
    (other / "holiday.jpg").write_bytes(b"mine")
    with pytest.raises(SystemExit, match=r"--export .*photos: holds files that are not a selection export "
                                         r"\(holiday\.jpg\)"):  # fmt: skip
        main([*base[:-1], str(other), "--num-views", "4"])
    assert [path.name for path in other.iterdir()] == ["holiday.jpg"]  # nothing removed, nothing written


def test_a_bank_json_that_is_not_json_is_named(tiny_banks, tiny_data_config, tmp_path):
    import shutil

    from data_gen.bank import BankConfig, make_banks

    banks = tmp_path / "banks"
    shutil.copytree(tiny_banks, banks)
    broken = find_banks(banks)[0] / "bank.json"
    broken.write_text("{cut")
    config = BankConfig(str(banks), str(tiny_data_config), "test", max_objects=2, num_views=96)
    with pytest.raises(BankError, match=rf"{broken}: not valid JSON"):
        make_banks(config, progress=False)


@pytest.mark.blender
def test_no_method_chooses_a_view_it_already_holds(tiny_banks):
    """A selector that always wants the view nearest the north pole: the bank offers it at every step
    (its candidates are its own views), so under the earlier rule it takes it again and again; under
    the rule (``distinct``, the default) every view it holds is new, and the logs say so."""
    from pun_lightning.avs.rollout import unheld
    from pun_lightning.avs.selectors import Choice, SelectorBase

    class NorthFirst(SelectorBase):
        def choose(self, candidates):
            return Choice(candidates[np.argmax(candidates[:, 2])])

        def observe(self, views):
            pass

    env = BankEnvironment(find_banks(tiny_banks)[0])

    def distinct_views(views) -> int:
        return len({tuple(np.round(c2w[:3, 3], 5)) for c2w in views.c2w})

    _, again = rollout(env, NorthFirst("north"), 6, 0, len(env.bank.views), distinct=False)
    assert distinct_views(again) < 6  # the earlier rule: the same bank view, chosen more than once
    log, views = rollout(env, NorthFirst("north"), 6, 0, len(env.bank.views))
    assert distinct_views(views) == 6
    heights = [step["c2w"][2][3] for step in log.steps]
    assert heights[1:] == sorted(heights[1:], reverse=True)  # each the highest of the views not yet held
    assert len(unheld(env.bank.views.directions, views)) == len(env.bank.views) - 6


def test_an_export_never_removes_or_writes_through_what_it_did_not_write(tiny_banks, tmp_path):
    """A user's own nerfstudio folder (a transforms.json and the images it lists) was taken for an
    earlier export and deleted, exit 0; an images/ symbolic link was written through."""
    from pun_lightning.app.avs_cli import main
    from pun_lightning.avs.export import EXPORT_MARK

    bank = str(find_banks(tiny_banks)[0])
    base = ["select", "--object", bank, "--method", "random", "--num-candidates", "16", "--score", "false",
            "--num-views", "3", "--export"]  # fmt: skip
    theirs = tmp_path / "my-capture"
    (theirs / "images").mkdir(parents=True)
    (theirs / "images" / "frame_0001.png").write_bytes(b"my photo")
    frames = [{"file_path": "images/frame_0001.png", "transform_matrix": np.eye(4).tolist()}]
    (theirs / "transforms.json").write_text(json.dumps({"camera_angle_x": 0.5, "frames": frames}))
    before = {path: path.read_bytes() for path in theirs.rglob("*") if path.is_file()}
    with pytest.raises(
        SystemExit,
        match=rf"--export .*my-capture: transforms\.json is not an export of "
        rf"pun-lightning \(it has no '{EXPORT_MARK}' key\); nothing was removed",
    ):
        main([*base, str(theirs)])
    assert {path: path.read_bytes() for path in theirs.rglob("*") if path.is_file()} == before

    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "0000.png").write_bytes(b"not yours")
    linked = tmp_path / "linked"
    linked.mkdir()
    (linked / "images").symlink_to(elsewhere, target_is_directory=True)
    with pytest.raises(SystemExit, match=r"--export .*linked: images is a symbolic link \(to .*elsewhere\)"):
        main([*base, str(linked)])
    assert (elsewhere / "0000.png").read_bytes() == b"not yours" and len(list(elsewhere.iterdir())) == 1

    ours = tmp_path / "ours"
    assert main([*base, str(ours)]) == 0
    transforms = json.loads((ours / "transforms.json").read_text())
    assert transforms[EXPORT_MARK] == 1
    victim = tmp_path / "victim.png"
    victim.write_bytes(b"keep me")
    transforms["frames"].append({"file_path": "../victim.png", "transform_matrix": np.eye(4).tolist()})
    (ours / "transforms.json").write_text(json.dumps(transforms))  # an export edited to list a file outside
    assert main([*base, str(ours)]) == 0  # replaced whole, the file outside left alone
    assert victim.read_bytes() == b"keep me"
    assert sorted(path.name for path in (ours / "images").iterdir()) == ["0000.png", "0001.png", "0002.png"]


@pytest.mark.blender
def test_a_bank_trains_the_field_on_cleaner_renders_and_keeps_upnets_input(tiny_data_config, tmp_path):
    """``field_samples``: the candidates' RGBA at more samples; their ``image`` (UPNet's input) is the render
    at the data config's samples, the same bytes as in a bank without it."""
    from data_gen.bank import BankConfig, make_banks

    banks = {}
    for name, extra in (("plain", {}), ("clean", {"field_samples": 32})):
        config = BankConfig(str(tmp_path / name), str(tiny_data_config), "test", max_objects=1, num_views=8, **extra)
        make_banks(config, progress=False)
        banks[name] = load_bank(find_banks(tmp_path / name)[0])
    plain, clean = banks["plain"], banks["clean"]
    np.testing.assert_array_equal(clean.views.image, plain.views.image)
    np.testing.assert_array_equal(clean.views.c2w, plain.views.c2w)
    assert not np.array_equal(clean.views.rgba, plain.views.rgba)
    assert clean.meta["field_samples"] == 32 and "field_samples" not in plain.meta


@pytest.mark.blender
def test_select_on_a_broken_mesh_or_with_a_render_typo_is_one_line(tiny_banks, tmp_path):
    """A broken mesh was a traceback (ObjectLoadError); a `--render` typo with a bank was ignored."""
    from pun_lightning.app.avs_cli import main

    mesh = tmp_path / "broken.obj"
    mesh.write_text("v 0 0 0\nf 1 2 3\n")
    with pytest.raises(SystemExit, match=r"^select: .*broken\.obj\): the file has no faces"):
        main(["select", "--object", str(mesh), "--method", "random", "--num-views", "2", "--score", "false"])
    bank = str(find_banks(tiny_banks)[0])
    with pytest.raises(SystemExit, match=r"render: unknown key\(s\) \['samplez'\].*did you mean 'samples'"):
        main(["select", "--object", bank, "--method", "random", "--num-views", "2", "--score", "false",
              "--render", "{samplez: 3}"])  # fmt: skip


def test_cap_lattice_keeps_a_small_budget_around_the_first_view_and_spreads_a_large_one(env):
    first = candidate_set(env, 0, 0, 32)[0]
    for budget, radius_deg in ((5, 60.0), (10, 90.0)):  # a quarter, a half of the sphere
        log, _ = rollout(env, make_selector("cap-lattice"), budget, seed=0, num_candidates=32)
        requested = np.asarray([step["requested"] for step in log.steps])
        np.testing.assert_allclose(requested[0], first)  # the shared first view
        angles = np.degrees(np.arccos(np.clip(requested @ first, -1, 1)))
        assert angles.max() <= radius_deg + 1e-6 and len(requested) == budget
    whole, _ = rollout(env, make_selector("cap-lattice"), 20, seed=0, num_candidates=32)
    spread = np.degrees(np.arccos(np.clip(np.asarray([s["requested"] for s in whole.steps]) @ first, -1, 1)))
    assert spread.max() > 150  # 20 views: the whole sphere, uniform-budget's lattice
    lattice, _ = rollout(env, make_selector("uniform-budget"), 20, seed=0, num_candidates=32)
    np.testing.assert_allclose([s["requested"] for s in whole.steps], [s["requested"] for s in lattice.steps])
