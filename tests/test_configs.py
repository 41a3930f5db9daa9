"""Every shipped YAML parses: data configs into GenerateConfig (through the real CLI parser)."""

import os
import runpy
import sys
from pathlib import Path

import pytest
import yaml

from data_gen.config import config_from_dict
from data_gen.plan import plan_chunks

REPO = Path(__file__).resolve().parents[1]
DATA_CONFIGS = sorted((REPO / "configs" / "data").glob("*.yaml"))


def test_there_are_data_configs():
    assert "quickstart.yaml" in [p.name for p in DATA_CONFIGS]


@pytest.mark.parametrize("path", DATA_CONFIGS, ids=lambda p: p.name)
def test_data_config_instantiates_and_plans(path, monkeypatch, capsys):
    config = config_from_dict(yaml.safe_load(path.read_text()))
    root = config.objects.root
    if config.objects.source == "shapenet" and not (REPO / root).is_dir() and not Path(root).is_dir():
        # ShapeNet is not here (it cannot be downloaded): planning must fail naming the folder
        with pytest.raises(FileNotFoundError, match=str(Path(root).name)):
            plan_chunks(config)
    else:
        chunks = plan_chunks(config)
        assert chunks and {chunk.split for chunk in chunks} == {"train", "val", "test", "heldout"}
    # ``python -m data_gen`` run in this process (runpy, as ``-m`` does): the parser and the entry module
    # are what is tested, and a subprocess would spend 15 s importing torch and torchmetrics again.
    monkeypatch.setenv("OMP_WAIT_POLICY", os.environ.get("OMP_WAIT_POLICY", "PASSIVE"))  # the entry module sets it
    monkeypatch.setattr(sys, "argv", ["python -m data_gen", "generate", "--config", str(path), "--print_config"])
    with pytest.raises(SystemExit) as exit_info:
        runpy.run_module("data_gen", run_name="__main__", alter_sys=True)
    assert exit_info.value.code in (0, None)
    printed = yaml.safe_load(capsys.readouterr().out)
    assert printed["render"]["resolution_px"] == config.render.resolution_px


def test_quickstart_data_is_small_and_covers_every_category():
    from data_gen.objects.procedural import CATEGORIES

    config = config_from_dict(yaml.safe_load((REPO / "configs" / "data" / "quickstart.yaml").read_text()))
    refs = config.objects.refs()
    assert {ref.category for ref in refs} == set(CATEGORIES)
    assert len(refs) * len(config.view_indices) >= 1000  # enough samples to train on
    assert config.render.resolution_px == 64 and config.nsides == (2,)


def test_selection_configs_parse_into_their_dataclasses():
    from data_gen.bank import bank_config_from_yaml
    from pun_lightning.app.avs_cli import _parser

    for path in sorted((REPO / "configs" / "avs").glob("*.yaml")):
        namespace = _parser().parse_args(["evaluate", "--config", str(path)])
        options = namespace.evaluate
        assert options.methods and (options.banks or options.suites)
        for name, suite in (options.suites or {}).items():  # each suite names its own banks and bank config
            assert suite["banks"] and (REPO / suite["bank_config"]).is_file(), (path.name, name)
    for path in sorted((REPO / "configs" / "bank").glob("*.yaml")):
        config = bank_config_from_yaml(path)
        assert (REPO / config.data_config).is_file()


def test_sweep_configs_plan_their_cells_and_every_cell_is_a_valid_evaluate_config(monkeypatch, tmp_path):
    from pun_lightning.app.evaluate import EvaluateConfig
    from pun_lightning.app.sweep import load_sweep_config, plan

    monkeypatch.chdir(REPO)  # config paths are relative to the repository root
    paths = sorted(path for path in (REPO / "configs" / "sweeps").rglob("*.yaml") if "include" not in path.parts)
    ablations = {"threshold", "policy", "coverage", "metric", "anchors", "data", "generalisation"}
    assert {path.stem for path in paths} >= ablations
    counts = {}
    for path in paths:
        config = load_sweep_config(path)
        work = plan(config)
        counts[str(path.relative_to(REPO / "configs" / "sweeps"))] = (len(work.datasets), len(work.models),
                                                                       len(work.evaluations))  # fmt: skip
        for task in work.evaluations.values():
            EvaluateConfig(**{**task["evaluate"], "ckpt": task["evaluate"].get("ckpt") or "unused"})
        config.reference_variant()
    assert counts["backbones.yaml"] == (0, 0, 3)
    assert counts["threshold.yaml"] == (0, 0, 6) and counts["policy.yaml"] == (0, 0, 7)
    assert counts["metric.yaml"] == (1, 12, 12)  # one dataset (the quickstart's own), a model per metric and seed
    assert counts["anchors.yaml"] == (1, 9, 9) and counts["data.yaml"] == (1, 12, 12)
    assert counts["paper/data.yaml"] == (0, 12, 12)  # the paper's dataset is made by data_gen beforehand
    assert counts["generalisation.yaml"] == (0, 0, 3)  # default, NUM-light and NUM-cam-dist banks
    assert counts["hull.yaml"] == (0, 0, 4)  # hull_alpha 0.5 / 0.25 / 0.1 and no hull, zipped
    # every size of data.yaml trains on the quickstart's own dataset (the sizes are train subsets of it)
    for name in ("metric.yaml", "data.yaml"):
        work = plan(load_sweep_config(REPO / "configs" / "sweeps" / name))
        assert [task["config"]["out_dir"] for task in work.datasets.values()] == ["data/quickstart"], name
    # 2 instances per category leave the categories no val or test objects: refused before anything runs
    from pun_lightning.app.sweep import SweepError

    two = tmp_path / "two.yaml"
    two.write_text(yaml.safe_dump({"name": "two", "out_dir": str(tmp_path / "two"), "fit": "configs/quickstart.yaml",
                                   "grid": {"generate.objects.instances_per_category": [2, 4]}}))  # fmt: skip
    with pytest.raises(SweepError, match=r"instances_per_category=2: 2 instances per category split 2 / 0 / 0"):
        plan(load_sweep_config(two))


def test_every_shipped_config_resolves_to_the_values_it_had_when_written_out_in_full():
    """The fit configs' links (model.num_anchors, model.image_size), the sweeps' include and the evaluate
    configs that state only what differs from the defaults resolve to what the configs said in full
    (tests/fixtures/resolved_configs.json; ``python tests/resolved_configs.py`` rewrites it)."""
    import json

    from resolved_configs import SNAPSHOT, resolved_configs

    expected = json.loads(SNAPSHOT.read_text())
    resolved = resolved_configs()
    assert sorted(resolved) == sorted(expected)
    for name, values in expected.items():
        assert resolved[name] == values, name


def test_bad_bank_and_evaluate_keys_are_named(tmp_path):
    import pytest

    from data_gen.bank import bank_config_from_yaml
    from pun_lightning.app.evaluate import EvaluateConfig

    bad = tmp_path / "bank.yaml"
    bad.write_text("out_dir: x\ndata_config: y\nnum_view: 3\n")
    with pytest.raises(ValueError, match="num_view"):
        bank_config_from_yaml(bad)
    with pytest.raises(ValueError, match="method 'best'"):
        EvaluateConfig(banks="b", methods=["best"])
    with pytest.raises(ValueError, match="exactly one of banks"):
        EvaluateConfig(methods=["random"])
