"""evaluate's cells as tasks: claims shared by runs on one folder, local workers, submitit, kill and resume."""

import dataclasses
import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
import yaml

from pun_lightning.app.evaluate import EvaluateConfig, evaluate
from pun_lightning.app.evaluate.cells import claim, claim_path, release


def _config(banks: Path, out: Path, **keys) -> EvaluateConfig:
    return EvaluateConfig(banks=str(banks), methods=["random", "uniform"], seeds=[0, 1], num_views=3,
                          num_candidates=8, score_at=[2, 3], coverage_px=32, surface_samples=500,
                          out_dir=str(out), resume=True, **keys)  # fmt: skip


def _scores(out: Path) -> dict[str, dict]:
    return {path.name: json.loads(path.read_text())["scores"] for path in sorted((out / "cells").glob("*.json"))}


def test_a_claimed_cell_is_left_to_its_holder_and_a_dead_holders_claim_is_taken_over(tiny_banks, tmp_path):
    """A cell that another live process has claimed is not scored (it is pending in the report), the
    others are; once the claim is gone it is scored on the next run and nothing else is scored again. A
    claim whose process is gone is taken over at once."""
    out = tmp_path / "run"
    config = _config(tiny_banks, out)
    first = evaluate(dataclasses.replace(config, methods=["random"], seeds=[0]), progress=False)
    name = next(iter(_scores(out)))
    held = out / "cells" / name.replace("random", "uniform")  # a cell of the full run not scored yet
    claim_path(held).write_text(json.dumps({"host": socket.gethostname(), "pid": os.getppid(), "started": time.time()}))
    report = evaluate(config, progress=False)
    assert held.name not in _scores(out) and len(_scores(out)) == 7
    assert any(cell["method"] == "uniform" and cell["seed"] == 0 for cell in report["pending"])
    assert [row for row in report["rows"] if row["method"] == "random" and row["seed"] == 0] == first["rows"]
    before = {path.name: path.stat().st_mtime_ns for path in (out / "cells").glob("*.json")}
    # its holder is gone: the claim names a process that has exited
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    claim_path(held).write_text(json.dumps({"host": socket.gethostname(), "pid": gone.pid, "started": time.time()}))
    report = evaluate(config, progress=False)
    assert held.name in _scores(out) and not report["pending"] and not claim_path(held).exists()
    after = {path.name: path.stat().st_mtime_ns for path in (out / "cells").glob("*.json")}
    assert {name: after[name] for name in before} == before  # nothing scored twice


def test_claims_are_exclusive_and_released_only_by_their_holder(tmp_path):
    cell = tmp_path / "cells" / "a__0__random__s0.json"
    assert claim(cell) and not claim(cell)  # the same process does not take its own claim twice
    holder = json.loads(claim_path(cell).read_text())
    assert holder["pid"] == os.getpid()
    claim_path(cell).write_text(json.dumps({**holder, "host": "elsewhere", "started": time.time() - 3600}))
    release(cell)  # another host's claim: left alone
    assert claim_path(cell).exists()
    assert not claim(cell, timeout_min=120) and claim(cell, timeout_min=30)  # an hour old: stale after 30 min
    release(cell)
    assert not claim_path(cell).exists()


def test_a_bad_executor_is_named(tiny_banks, tmp_path):
    with pytest.raises(ValueError, match=r"evaluate: executor.workers: 0; expected a positive number"):
        _config(tiny_banks, tmp_path, executor={"name": "local", "workers": 0})
    with pytest.raises(ValueError, match=r"evaluate: executor.name: 'ray' is not one of \['local', 'slurm'\]"):
        _config(tiny_banks, tmp_path, executor={"name": "ray"})
    with pytest.raises(ValueError, match=r"executor: unknown key\(s\) \['gpus'\]"):
        _config(tiny_banks, tmp_path, executor={"name": "local", "gpus": 1})


@pytest.mark.slow  # two spawned worker processes
def test_two_local_workers_score_the_cells_of_the_serial_run_to_the_bit(tiny_banks, tmp_path):
    serial = _config(tiny_banks, tmp_path / "serial", executor={"name": "local", "threads": 1})
    parallel = _config(tiny_banks, tmp_path / "parallel", executor={"name": "local", "workers": 2, "threads": 1})
    one, two = evaluate(serial, progress=False), evaluate(parallel, progress=False)
    assert len(_scores(tmp_path / "serial")) == 8
    assert _scores(tmp_path / "serial") == _scores(tmp_path / "parallel")
    assert one["rows"] == two["rows"]  # the same rows in the same order
    assert (tmp_path / "serial" / "scores.csv").read_text() == (tmp_path / "parallel" / "scores.csv").read_text()


def _command(config: Path) -> list[str]:
    return [sys.executable, "-m", "pun_lightning", "evaluate", "--config", str(config)]


@pytest.mark.slow  # evaluate in subprocesses: killed mid-run, resumed; two at once
def test_a_submitit_run_killed_halfway_resumes_without_scoring_a_cell_twice(tiny_banks, tmp_path):
    out = tmp_path / "run"
    debug = {"name": "slurm", "cluster": "debug", "parameters": {"timeout_min": 10}}
    keys = {"banks": str(tiny_banks), "methods": ["random", "uniform", "farthest"], "seeds": [0, 1, 2],
            "num_views": 3, "num_candidates": 8, "score_at": [3], "coverage_px": 32, "surface_samples": 500,
            "out_dir": str(out), "resume": True, "executor": debug}  # fmt: skip
    config = tmp_path / "evaluate.yaml"
    config.write_text(yaml.safe_dump(keys))
    process = subprocess.Popen(_command(config), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                               start_new_session=True)  # fmt: skip
    deadline = time.time() + 300
    while len(list((out / "cells").glob("*.json"))) < 3 and time.time() < deadline and process.poll() is None:
        time.sleep(0.05)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait()
    kept = _scores(out)
    assert 3 <= len(kept) < 18, "the kill should land between the first and the last cell"
    mtimes = {path.name: path.stat().st_mtime_ns for path in (out / "cells").glob("*.json")}
    resumed = subprocess.run(_command(config), capture_output=True, text=True, check=True)
    scored_again = [line for line in resumed.stdout.splitlines() if " views  PSNR " in line]
    assert len(scored_again) == 18 - len(kept)  # only the missing cells, the killed one's claim taken over
    assert {name: path.stat().st_mtime_ns for name, path in ((p.name, p) for p in (out / "cells").glob("*.json"))
            if name in mtimes} == mtimes  # fmt: skip
    assert len(_scores(out)) == 18 and not list((out / "cells").glob("*.claim"))
    assert (out / "submitit").is_dir() and (out / "submissions.jsonl").is_file()
    # two runs started at once on one folder: every cell scored once, by one of them
    shared = tmp_path / "shared.yaml"
    shared.write_text(yaml.safe_dump({**keys, "out_dir": str(tmp_path / "shared"), "executor": {"name": "local"}}))
    runs = [subprocess.Popen(_command(shared), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
            for _ in range(2)]  # fmt: skip
    outputs = [run.communicate(timeout=600)[0] for run in runs]
    assert all(run.returncode == 0 for run in runs), outputs
    scored = [line.split(":")[0] for text in outputs for line in text.splitlines() if " views  PSNR " in line]
    assert len(scored) == len(set(scored)) == 18, outputs


VERDICT_CELLS = Path(__file__).resolve().parents[2] / "studies" / "verdict" / "results" / "num-inst" / "cells"


@pytest.mark.parametrize(
    "damage, reason",
    [
        (lambda r: r["scores"].pop("20"), r"it scores at \['10', '5'\] views, not at the 3 numbers"),
        (lambda r: r["scores"]["20"].update(psnr=float("nan")), r"has values that are not finite numbers \(psnr\)"),
        (lambda r: r.update(method="uniform"), r"its method is 'uniform', the cell's is 'random'"),
        (lambda r: r["scores"].update({"20": "28.4"}), r"its score at 20 views is not a mapping of metrics"),
        (lambda r: r.update(timing=[]), r"its settings, scores and timing must be JSON objects"),
    ],
    ids=["missing-score", "nan", "method-edited", "wrong-type", "timing-list"],
)
def test_a_cell_that_parses_is_not_trusted_unless_it_is_whole(damage, reason, tmp_path, capsys):
    """A cell missing one score counted as finished and shrank n in the 20-view row; a NaN dropped out of a
    column; an edited method was accepted; wrong types crashed the report naming no file."""
    from pun_lightning.app.evaluate.cells import read_cell

    source = next(VERDICT_CELLS.glob("*__random__s0.json"))
    record = json.loads(source.read_text())
    name, seed = record["timing"]["object"], record["timing"]["seed"]
    cell = tmp_path / source.name
    cell.write_text(json.dumps(record))
    assert read_cell(cell, record["settings"], "random", name, seed) == record  # whole: kept
    damage(record)
    cell.write_text(json.dumps(record))
    assert read_cell(cell, record["settings"] if isinstance(record.get("settings"), dict) else {}, "random", name,
                     seed) is None  # fmt: skip
    assert not cell.exists() and (tmp_path / f"{source.name}.corrupt").exists()
    assert re.search(reason, capsys.readouterr().err)


def test_a_second_corrupt_cell_keeps_the_first(tmp_path):
    from pun_lightning.formats.records import set_aside

    cell = tmp_path / "a.json"
    for text in ("{cut", "{cut again"):
        cell.write_text(text)
        set_aside(cell, "test", "evaluate", "again")
    assert sorted(path.name for path in tmp_path.iterdir()) == ["a.json.corrupt", "a.json.corrupt.1"]
    assert (tmp_path / "a.json.corrupt").read_text() == "{cut"


@pytest.mark.parametrize(
    "key, value, message",
    [
        ("cr_threshold", float("nan"), "cr_threshold must be a positive distance, got nan"),
        ("cr_threshold", -1.0, "cr_threshold must be a positive distance, got -1.0"),
        ("max_objects", -1, "max_objects must be a positive object count or null, got -1"),
        ("object_scale", 0.0, "object_scale must be a positive length or null, got 0.0"),
        ("object_scale", float("nan"), "object_scale must be a positive length or null, got nan"),
        ("score_at", [0, 5], r"score_at: \[0\] are not numbers of views"),
        ("score_at", [25, 30], r"score_at: none of \[25, 30\] is at most num_views 20: nothing would be scored"),
        ("holdout_views", 0, "holdout_views must be a positive number of views or null, got 0"),
        ("lpips_weights", "/nonexistent/vgg.pth", "lpips_weights: /nonexistent/vgg.pth is not a file"),
    ],
)
def test_values_that_gave_wrong_tables_are_refused_naming_the_key(key, value, message, tmp_path):
    from pun_lightning.app.evaluate import EvaluateConfig

    with pytest.raises(ValueError, match=rf"^evaluate: {message}"):
        EvaluateConfig(methods=["random"], banks=str(tmp_path), **{key: value})


@pytest.mark.skipif(torch.cuda.is_available(), reason="the case of a login node without a GPU")
def test_a_slurm_run_for_gpu_nodes_plans_on_a_login_node_without_one(tiny_checkpoint, tiny_banks, tmp_path):
    """With ``executor: slurm`` the cells load the model on their nodes' device; the submitting process only
    plans, and loaded the model on ``radiance_field.device`` (cuda), which a CPU login node refused."""
    from pun_lightning.app.evaluate import EvaluateConfig, evaluate

    checkpoint, _ = tiny_checkpoint
    config = EvaluateConfig(out_dir=str(tmp_path / "eval"), banks=str(tiny_banks), ckpt=checkpoint,
                            methods=["pun"], seeds=[0], num_views=2, num_candidates=8, score_at=[2], resume=True,
                            scored_only=True, executor={"name": "slurm", "cluster": "debug"},
                            radiance_field={"device": "cuda"})  # fmt: skip
    result = evaluate(config, progress=False)
    assert len(result["pending"]) == 2 and not result["rows"]  # planned: 2 objects, nothing scored here
