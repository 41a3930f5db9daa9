"""The installed layout: the CLI entry point, README ↔ CI (no bpy in the core: tests/test_layers.py)."""

import re
import runpy
import sys
from pathlib import Path

import pytest

from pun_lightning.app import train as cli

REPO = Path(__file__).resolve().parents[1]


def test_module_entry_point_lists_the_lightning_subcommands(monkeypatch, capsys):
    """``python -m pun_lightning --help``, run in this process by runpy as ``-m`` does (a subprocess
    would spend 18 s importing torch, lightning and timm again; tests/test_layers.py imports the
    installed package from outside the repository in one)."""
    monkeypatch.setattr(sys, "argv", ["python -m pun_lightning", "--help"])
    with pytest.raises(SystemExit) as exit_info:
        runpy.run_module("pun_lightning", run_name="__main__", alter_sys=True)
    assert exit_info.value.code in (0, None)
    out = capsys.readouterr().out
    for subcommand in ("fit", "validate", "test", "predict"):
        assert subcommand in out


def test_cli_rejects_a_missing_config(tmp_path):
    with pytest.raises(SystemExit):
        cli.main(["fit", "--config", str(tmp_path / "absent.yaml")])


def test_readme_commands_are_the_ci_commands():
    ci_script = (REPO / ".ci" / "run").read_text()
    readme = (REPO / "README.md").read_text()
    for name in ("SETUP_COMMAND", "TEST_COMMAND", "SLOW_COMMAND"):
        match = re.search(rf"^{name}='([^']+)'$", ci_script, flags=re.MULTILINE)
        assert match, f".ci/run must define {name}='...'"
        assert f"\n{match.group(1)}\n" in readme, f"README.md must show .ci/run's {name} verbatim: {match.group(1)}"
    assert "python -m pun_lightning fit --config configs/quickstart.yaml" in readme
