"""Ablation sweeps (``python -m pun_lightning sweep``): grids of real evaluate and fit cells at tiny size."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from pun_lightning.app.sweep import SweepError, load_sweep_config, plan, run, status, write_table

pytestmark = pytest.mark.blender  # the view banks are rendered with bpy

EVALUATE = {
    "methods": ["random"],
    "seeds": [0],
    "num_views": 3,
    "num_candidates": 16,
    "score_at": [2, 3],
    "coverage_px": 32,
    "surface_samples": 2000,
}


def _write(path: Path, data: dict) -> Path:
    path.write_text(yaml.safe_dump(data))
    return path


def _evaluate_sweep(tmp_path: Path, banks: Path, out: str, **keys) -> Path:
    evaluate = _write(tmp_path / "evaluate.yaml", {**EVALUATE, "banks": str(banks)})
    sweep = {"name": "tiny", "out_dir": str(tmp_path / out), "evaluate": str(evaluate), "wandb": False,
             "grid": {"evaluate.num_views": [2, 3], "evaluate.methods": [["random"], ["uniform"]]},
             "reference": {"evaluate.num_views": 3, "evaluate.methods": ["uniform"]}, **keys}  # fmt: skip
    return _write(tmp_path / f"{out}.yaml", sweep)


@pytest.mark.slow  # a subprocess killed mid-run, then 8 evaluations
def test_a_killed_sweep_finishes_only_its_missing_cells_and_tabulates_as_an_uninterrupted_one(tiny_banks, tmp_path):
    killed = _evaluate_sweep(tmp_path, tiny_banks, "killed")
    cells = Path(load_sweep_config(killed).out_dir) / "cells"
    command = [sys.executable, "-m", "pun_lightning", "sweep", "run", "--config", str(killed)]
    process = subprocess.Popen(command, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 300
        while not list(cells.glob("*/result.json")) and process.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
    finally:
        os.killpg(process.pid, signal.SIGKILL)
        process.wait()
    finished = len(list(cells.glob("*/result.json")))
    assert 0 < finished < 4, "the kill should land between the first and the last cell"
    config = load_sweep_config(killed)
    assert status(config)["cells"] == (finished, 4)
    result = run(config)
    assert len(result["submitted"]["cells"]) == 4 - finished and not result["failures"]
    assert status(config)["cells"] == (4, 4)

    whole = load_sweep_config(_evaluate_sweep(tmp_path, tiny_banks, "whole"))
    assert len(run(whole)["submitted"]["cells"]) == 4
    assert write_table(config).read_text() == write_table(whole).read_text()
    table = (Path(whole.out_dir) / "table.md").read_text()
    assert '| uniform · methods=["uniform"] · num_views=3 | 3 | ' in table and "| reference | reference |" in table
    assert (Path(whole.out_dir) / "table.png").stat().st_size > 0
    assert len((Path(whole.out_dir) / "table.csv").read_text().splitlines()) == 1 + 4
    assert run(whole)["submitted"]["cells"] == []  # everything is finished: nothing runs again


@pytest.mark.slow  # two evaluations
def test_a_method_reference_compares_each_variant_with_its_own_method(tiny_banks, tmp_path):
    """``reference: {method: uniform}``: every row against uniform in its own variant (generalisation.yaml)."""
    config = load_sweep_config(_evaluate_sweep(
        tmp_path, tiny_banks, "within", grid={"evaluate.num_views": [2, 3]}, reference={"method": "uniform"},
        fixed={"evaluate.methods": ["random", "uniform"]},
    ))  # fmt: skip
    assert not run(config)["failures"]
    table = write_table(config).read_text()
    assert "Reference: uniform of each variant." in table
    rows = {line.split(" | ")[0].lstrip("| "): line for line in table.splitlines() if "num_views=" in line}
    assert set(rows) == {f"{m} · num_views={n}" for m in ("random", "uniform") for n in (2, 3)}
    for views in (2, 3):
        assert rows[f"uniform · num_views={views}"].endswith("| reference | reference |")
        assert "reference" not in rows[f"random · num_views={views}"]  # a paired difference with an interval
        assert " [" in rows[f"random · num_views={views}"]


@pytest.mark.slow  # two tiny fits and four evaluations
def test_fit_cells_share_one_model_per_fit_config_and_slurm_reruns_submit_only_the_unfinished(
    tiny_banks, tiny_dataset, tmp_path
):
    fit = yaml.safe_load(Path("tests/conf/tiny_upnet.yaml").read_text())
    fit["data"]["root"] = str(tiny_dataset)
    fit["trainer"].update(enable_checkpointing=True, callbacks=[
        {"class_path": "lightning.pytorch.callbacks.ModelCheckpoint", "init_args": {"save_last": True}}],
        logger={"class_path": "lightning.pytorch.loggers.WandbLogger",
                "init_args": {"project": "pun-lightning", "offline": True}})  # fmt: skip
    fit = _write(tmp_path / "fit.yaml", fit)
    evaluate = _write(tmp_path / "evaluate.yaml", {**EVALUATE, "banks": str(tiny_banks), "methods": ["pun"]})
    sweep = {"name": "fits", "out_dir": str(tmp_path / "fits"), "fit": str(fit), "evaluate": str(evaluate),
             "grid": {"fit.seed_everything": [0, 1], "evaluate.policy.threshold": [0.0, 0.2]},
             "fixed": {"fit.data.metric": "psnr"},  # a string override reaches the fit as the string
             "reference": {"evaluate.policy.threshold": 0.2}, "wandb": True, "test_after_fit": True,
             "executor": {"name": "slurm", "cluster": "debug", "parameters": {"timeout_min": 10}}}  # fmt: skip
    config = load_sweep_config(_write(tmp_path / "sweep.yaml", sweep))
    work = plan(config)
    assert len(work.cells) == 4 and len(work.models) == 2 and len(work.evaluations) == 4 and not work.datasets
    result = run(config)
    assert not result["failures"] and len(result["submitted"]["models"]) == 2
    out = Path(config.out_dir)
    submissions = [json.loads(line) for line in (out / "submissions.jsonl").read_text().splitlines()]
    assert sorted(s["wave"] for s in submissions) == ["cells"] * 4 + ["models"] * 2
    # each cell evaluated its own model's checkpoint
    for cell in work.cells:
        record = json.loads((out / "cells" / cell.name / "result.json").read_text())
        assert record["ckpt"].startswith(str(out / "models" / cell.model))
        assert list((out / "cells" / cell.name).glob("wandb/offline-run-*"))  # one offline W&B run per cell
    for model in work.models:  # and one per fit, though both fits ran in this process
        assert len(list((out / "models" / model).glob("wandb/offline-run-*"))) == 1, model
    table = write_table(config).read_text()
    assert "pun · policy.threshold=0.0" in table and "seed_everything" not in table.split("Mean ±")[0]
    # the models' test metrics beside it: one row, each of the 2 models counted once (4 cells share them)
    models = (out / "models.md").read_text().splitlines()
    models = [line for line in models if line.startswith("| ") and "---" not in line]
    assert len(models) == 2 and " | 2 | " in models[1] and "pearson" in models[0], models
    # a lost cell result: the rerun submits that one cell, and no model
    (out / "cells" / work.cells[1].name / "result.json").unlink()
    again = run(config)
    assert again["submitted"] == {"data": [], "models": [], "cells": [work.cells[1].name]}
    submissions = (out / "submissions.jsonl").read_text().splitlines()
    assert len(submissions) == 7 and json.loads(submissions[-1])["wave"] == "cells"
    assert write_table(config).read_text() == table


def test_a_failed_cell_is_recorded_in_its_folder_the_others_go_on_and_the_table_lists_it(tiny_banks, tmp_path,
                                                                                        capsys):  # fmt: skip
    from pun_lightning.app.sweep.runner import claim

    config = load_sweep_config(_evaluate_sweep(tmp_path, tiny_banks, "failing", grid={"evaluate.num_views": [2, 500]},
                                               reference={"evaluate.num_views": 2}))  # fmt: skip
    result = run(config)
    assert [failure["overrides"] for failure in result["failures"]] == [{"evaluate.num_views": 500}]
    assert status(config)["cells"] == (1, 2)  # the other cell went on
    work = plan(config)
    failed = next(cell for cell in work.cells if cell.overrides["evaluate.num_views"] == 500)
    record = json.loads((Path(config.out_dir) / "cells" / failed.name / "error.json").read_text())
    assert "num_views must be in 1..96" in record["reason"]
    table = write_table(config).read_text()
    assert "1 of 2 cells finished; 1 failed (listed at the end)." in table
    line = next(line for line in table.splitlines() if line.startswith("| num_views=500 |"))
    assert f"| cell {failed.name} | " in line and "num_views must be in 1..96" in line
    assert f"cells/{failed.name}/error.json" in line
    from pun_lightning.app.sweep.cli import main

    assert main(["status", "--config", str(tmp_path / "failing.yaml")]) == 0
    assert "cells: 1 / 2 finished, 1 failed (error.json)" in capsys.readouterr().out
    # another sweep in this folder is refused, and so is a second run of this one while the first holds it
    other = load_sweep_config(_evaluate_sweep(tmp_path, tiny_banks, "failing", name="another"))
    with pytest.raises(SweepError, match=r"failing holds another sweep \(name 'tiny' in .*sweep\.yaml; this one has "
                                         r"name 'another'\): give this sweep its own out_dir"):  # fmt: skip
        run(other)
    with claim(config):
        with pytest.raises(SweepError, match=rf"failing is being written by another sweep run \(pid {os.getpid()} "):
            run(config)
    assert run(config)["submitted"]["cells"] == [failed.name]  # a rerun runs the failed cell again


def test_sweep_configs_are_checked_before_anything_runs(tiny_banks, tmp_path):
    evaluate = _write(tmp_path / "evaluate.yaml", {**EVALUATE, "banks": str(tiny_banks)})
    base = {"name": "bad", "out_dir": str(tmp_path / "bad"), "evaluate": str(evaluate)}
    cases = {
        "policy.threshold: a key starts with one of": {"grid": {"policy.threshold": [0.1]}},
        "evaluate.polcy.threshold: evaluate: unknown key(s) ['polcy']": {"grid": {"evaluate.polcy.threshold": [0.1]}},
        # a typo one level down was taken, and gave a table of identical rows with exit 0
        "evaluate.policy.treshold: evaluate.policy: unknown key(s) ['treshold']": {
            "grid": {"evaluate.policy.treshold": [0.1, 0.2]}
        },
        "evaluate.radiance_field.iteratons: .*did you mean 'iterations'": {
            "fixed": {"evaluate.radiance_field.iteratons": 10}
        },
        "the sweep has no fit config": {"grid": {"fit.data.metric": ["ssim"]}},
        "lists of different lengths": {"zip": [{"evaluate.num_views": [2, 3], "evaluate.seeds": [[0]]}]},
        "expected a non-empty list": {"grid": {"evaluate.num_views": 3}},
        "matches 0 variants": {"grid": {"evaluate.num_views": [2, 3]}, "reference": {"evaluate.num_views": 4}},
        "executor.name: 'pbs'": {"executor": {"name": "pbs"}},
        "unknown key(s) ['grids']": {"grids": {}},
    }
    for message, keys in cases.items():
        with pytest.raises(SweepError, match=message.replace("(", r"\(").replace(")", r"\)").replace("[", r"\[")):
            load_sweep_config(_write(tmp_path / "sweep.yaml", {**base, **keys}))
    # a typo inside the evaluate config itself is refused when the sweep is read, not after the fits
    typo = _write(tmp_path / "typo.yaml", {**EVALUATE, "banks": str(tiny_banks), "radiance_field": {"iteratons": 3}})
    with pytest.raises(SweepError, match=r"typo\.yaml: radiance_field: unknown key\(s\) \['iteratons'\]"):
        load_sweep_config(_write(tmp_path / "sweep.yaml", {**base, "evaluate": str(typo)}))
    zipped = load_sweep_config(_write(tmp_path / "zip.yaml", {**base, "grid": {"evaluate.seeds": [[0], [1]]},
                                                              "zip": [{"evaluate.num_views": [2, 3],
                                                                       "evaluate.score_at": [[2], [3]]}]}))  # fmt: skip
    assert [cell["evaluate.num_views"] for cell in zipped.variants()] == [2, 3, 2, 3]
    assert all(cell["evaluate.score_at"] == [cell["evaluate.num_views"]] for cell in zipped.variants())


def test_a_bad_evaluate_value_stops_the_sweep_before_the_first_wave(tiny_banks, tmp_path):
    """A radiance-field setting that the field refuses used to stop ``sweep run`` only before the cells,
    after every model had been trained; every cell's config is built before anything runs."""
    evaluate = _write(tmp_path / "evaluate.yaml", {**EVALUATE, "banks": str(tiny_banks)})
    config = load_sweep_config(_write(tmp_path / "sweep.yaml", {
        "name": "bad-value", "out_dir": str(tmp_path / "out"), "evaluate": str(evaluate),
        "grid": {"evaluate.radiance_field.iterations": [10, 0]}}))  # fmt: skip
    with pytest.raises(SweepError, match=r"cell \{'evaluate.radiance_field.iterations': 0\}: radiance_field: invalid "
                                         r"iterations=0"):  # fmt: skip
        run(config)
    assert not (tmp_path / "out" / "cells").exists()


def test_a_corrupt_result_is_kept_aside_counted_unfinished_and_made_again(tiny_banks, tmp_path, capsys):
    """A ``result.json`` that is not JSON counted as finished, and ``run`` and ``table`` crashed with a
    JSONDecodeError that named no file."""
    config = load_sweep_config(_evaluate_sweep(tmp_path, tiny_banks, "corrupt", grid={"evaluate.num_views": [2, 3]},
                                               reference={"evaluate.num_views": 3}))  # fmt: skip
    run(config)
    results = sorted(Path(config.out_dir).glob("cells/*/result.json"))
    assert len(results) == 2
    original = results[0].read_text()
    results[0].write_text(original[: len(original) // 2])  # cut short
    assert status(config)["cells"] == (1, 2)
    assert f"{results[0]} is not a readable record" in capsys.readouterr().err
    assert results[0].with_name("result.json.corrupt").read_text() == original[: len(original) // 2]  # kept
    assert "1 of 2 cells finished" in write_table(config).read_text()  # the table of what is readable
    assert run(config)["submitted"]["cells"] == [results[0].parent.name] and status(config)["cells"] == (2, 2)
    assert results[0].read_text() != original[: len(original) // 2]


def test_two_processes_rewriting_one_record_both_finish_and_leave_it_whole(tmp_path):
    """Two ``evaluate`` stages of one suite, started together, rewrite its ``banks.json``: with one
    temporary name for both, one renamed the other's file away and stopped with FileNotFoundError
    on ``banks.json.tmp`` before scoring a cell."""
    record = tmp_path / "banks.json"
    writer = (
        "import sys; from pathlib import Path; from pun_lightning.formats.records import write_json_atomic\n"
        "for _ in range(400):\n"
        "    write_json_atomic(Path(sys.argv[1]), {'writer': sys.argv[2], 'banks': list(range(200))})"
    )
    writers = [subprocess.Popen([sys.executable, "-c", writer, str(record), name], stderr=subprocess.PIPE, text=True)
               for name in ("a", "b")]  # fmt: skip
    errors = [process.communicate(timeout=120)[1] for process in writers]
    assert [process.returncode for process in writers] == [0, 0], errors
    assert json.loads(record.read_text())["banks"] == list(range(200))
    assert list(tmp_path.iterdir()) == [record]  # no temporary file left behind


def test_refusals_of_sweep_run_are_one_line(tiny_banks, tmp_path, monkeypatch):
    """A second concurrent ``sweep run`` printed a traceback; a full disk was a bare ENOSPC naming no file."""
    import errno
    import fcntl

    from pun_lightning.app import cli
    from pun_lightning.app.sweep import runner

    path = _evaluate_sweep(tmp_path, tiny_banks, "held")
    out = Path(load_sweep_config(path).out_dir)
    out.mkdir(parents=True)
    with open(out / runner.LOCK_FILE, "a+") as lock:  # another run holds the folder
        fcntl.flock(lock, fcntl.LOCK_EX)
        with pytest.raises(SystemExit) as refused:
            cli.main(["sweep", "run", "--config", str(path)])
    assert "is being written by another sweep run" in str(refused.value.code) and "\n" not in str(refused.value.code)

    def disk_full(config):
        raise OSError(errno.ENOSPC, "No space left on device", str(out / "cells" / "abc" / "result.json.tmp"))

    monkeypatch.setattr(runner, "run", disk_full)  # the disk cannot be filled here: the write that fails is
    with pytest.raises(SystemExit) as refused:
        cli.main(["sweep", "run", "--config", str(path)])
    assert str(refused.value.code) == (
        f"sweep: no space left on the device writing {out}/cells/abc/result.json.tmp; "
        "free some space and run the same command again: what was finished is kept"
    )


@pytest.mark.blender  # tiny_banks
def test_sweep_table_before_a_run_is_one_line(tiny_banks, tmp_path):
    """It was a FileNotFoundError traceback."""
    from pun_lightning.app.sweep.cli import main

    sweep = _evaluate_sweep(tmp_path, tiny_banks, "unrun")
    with pytest.raises(SystemExit, match=r"^sweep: .*unrun: no finished cells yet \(python -m pun_lightning sweep run"):
        main(["table", "--config", str(sweep)])


def test_a_sweep_names_what_it_cannot_read_in_one_line(tiny_banks, tmp_path):
    """Sweep YAML that is not YAML and a --set value that is not YAML were tracebacks; a reference method
    that no cell runs and a seed key that is not swept were accepted (a table with no reference; one-seed
    rows); a key set twice in a YAML file kept its last value in silence."""
    from pun_lightning.app.sweep.cli import main

    evaluate = _write(tmp_path / "evaluate.yaml", {**EVALUATE, "banks": str(tiny_banks)})
    base = {"name": "bad", "out_dir": str(tmp_path / "bad"), "evaluate": str(evaluate)}
    broken = tmp_path / "broken.yaml"
    broken.write_text("name: x\nout_dir: y\n  grid: [\n")
    with pytest.raises(SystemExit, match=r"^sweep: .*broken\.yaml: not valid YAML \(line 3, column 7\)"):
        main(["status", "--config", str(broken)])
    good = _write(tmp_path / "good.yaml", {**base, "grid": {"evaluate.num_views": [2, 3]}})
    with pytest.raises(SystemExit, match=r"^sweep: --set 'grid=\[': the value is not YAML"):
        main(["status", "--config", str(good), "--set", "grid=["])
    twice = tmp_path / "twice.yaml"
    twice.write_text(good.read_text() + "name: again\n")
    with pytest.raises(SystemExit, match=r"twice\.yaml: sets a key twice \(key 'name' on lines \d+ and \d+\)"):
        main(["status", "--config", str(twice)])
    for message, keys in {
        r"reference: method 'nosuch'": {"reference": {"method": "nosuch"}},
        r"reference: method 'wd' is not one of the methods the cells run": {"reference": {"method": "wd"}},
        r"seed_keys: \['fit.seed_everyting'\] are not swept keys": {"seed_keys": ["fit.seed_everyting"]},
    }.items():
        with pytest.raises(SweepError, match=message):
            load_sweep_config(_write(tmp_path / "sweep.yaml", {**base, "grid": {"evaluate.num_views": [2, 3]}, **keys}))


def test_a_config_file_that_sets_a_key_twice_is_refused_by_every_command(tmp_path):
    """jsonargparse kept the last of two values in silence: ``seeds: [0]`` then ``seeds: [1]`` ran seed 1."""
    from data_gen.cli import main as data_gen
    from pun_lightning.app.cli import main as pun_lightning

    config = tmp_path / "twice.yaml"
    config.write_text("out_dir: a\nseeds: [0]\nseeds: [1]\n")
    for name, main, command in (("evaluate", pun_lightning, "evaluate"), ("fit", pun_lightning, "fit"),
                                ("data_gen", data_gen, "generate")):  # fmt: skip
        with pytest.raises(SystemExit) as refused:
            main([command, "--config", str(config)])
        assert str(refused.value.code).startswith(f"{name}: {config}: sets a key twice (key 'seeds' on lines 2 and "
                                                  "3); keep one"), refused.value.code  # fmt: skip
        assert "\n" not in str(refused.value.code)
    assert not (tmp_path / "a").exists()
    from pun_lightning.app.config_files import check_command_line
    from pun_lightning.settings import duplicate_keys

    assert duplicate_keys("a: {b: 1, b: 2}\nc: [{d: 1}, {d: 1, d: 2}]\n") == [
        "key 'd' on lines 2 and 2", "key 'b' on lines 1 and 1"]  # fmt: skip
    check_command_line([])  # and a YAML value on a command line
    from jsonargparse import ArgumentParser

    parser = ArgumentParser(exit_on_error=False)
    parser.add_argument("--policy", type=dict)
    with pytest.raises(Exception, match='Parser key "policy"'):  # refused, not the last value kept
        parser.parse_args(["--policy", "{threshold: 0.1, threshold: 0.2}"])
    assert parser.parse_args(["--policy", "{threshold: 1e-3}"]).policy == {"threshold": 0.001}  # its float rule kept
