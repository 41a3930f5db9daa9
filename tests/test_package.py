"""The installed layout: importable packages, no bpy in the core, the CLI entry point, README ↔ CI."""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from pun_lightning.app import train as cli

REPO = Path(__file__).resolve().parents[1]


def _run_python(code: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {key: value for key, value in os.environ.items() if key != "PYTHONPATH"}
    return subprocess.run([sys.executable, "-c", code], cwd=cwd, env=env, capture_output=True, text=True, timeout=120)


def test_core_imports_without_bpy_from_any_directory(tmp_path):
    result = _run_python(
        "import sys, pun_lightning, pun_lightning.geometry, pun_lightning.app.cli, data_gen, callbacks; "
        "assert 'bpy' not in sys.modules, 'the core imported bpy'; "
        "print(pun_lightning.geometry.load_eval_poses().c2w.shape)",
        cwd=tmp_path,
    )
    assert result.returncode == 0, result.stderr
    assert "(40, 4, 4)" in result.stdout


def test_module_entry_point_lists_the_lightning_subcommands(tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "pun_lightning", "--help"], cwd=tmp_path, capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stderr
    for subcommand in ("fit", "validate", "test", "predict"):
        assert subcommand in result.stdout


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
