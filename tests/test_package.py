"""The installed layout: the CLI entry point, README ↔ CI (no bpy in the core: tests/test_layers.py)."""

import re
import runpy
import subprocess
import sys
from pathlib import Path

import pytest

from pun_lightning.app import train as cli

REPO = Path(__file__).resolve().parents[1]


def test_module_entry_point_lists_every_command_without_importing_the_stack():
    """``python -m pun_lightning --help`` lists the eight commands with a line each, and ``sweep --help``
    its options, importing neither torch nor Lightning (a subprocess: a fresh interpreter's modules)."""
    code = (
        "import runpy, sys\n"
        "for argv in (['--help'], ['sweep', '--help']):\n"
        "    sys.argv = ['python -m pun_lightning', *argv]\n"
        "    try:\n"
        "        runpy.run_module('pun_lightning', run_name='__main__', alter_sys=True)\n"
        "    except SystemExit as done:\n"
        "        assert done.code in (0, None), done.code\n"
        "heavy = sorted(name for name in ('torch', 'lightning', 'timm', 'numpy') if name in sys.modules)\n"
        "print('heavy:', heavy)\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, cwd=REPO)
    assert result.returncode == 0, result.stderr[-2000:]
    lines = result.stdout.splitlines()
    for command in ("fit", "validate", "test", "predict", "select", "evaluate", "sweep", "next-view"):
        assert any(line.split()[:1] == [command] and len(line.split()) > 2 for line in lines), command
    assert "{run,status,table}" in result.stdout and "heavy: []" in result.stdout


def test_the_training_commands_are_lightnings(monkeypatch, capsys):
    monkeypatch.setattr(sys, "argv", ["python -m pun_lightning", "fit", "--help"])
    with pytest.raises(SystemExit) as exit_info:
        runpy.run_module("pun_lightning", run_name="__main__", alter_sys=True)
    assert exit_info.value.code in (0, None)
    assert "--trainer" in capsys.readouterr().out


def test_an_unknown_command_is_named():
    from pun_lightning.app.cli import main

    assert main(["fitt"]) == 2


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
