"""The installed layout: the CLI entry point, README ↔ CI (no bpy in the core: tests/test_layers.py)."""

import ast
import importlib
import re
import runpy
import subprocess
import sys
from pathlib import Path

import pytest

from pun_lightning.app import train as cli

REPO = Path(__file__).resolve().parents[1]


def help_in_a_fresh_interpreter(
    package: str, argvs: list[list[str]], watched: tuple[str, ...], timeout: int = 120
) -> tuple[str, list[str]]:
    """Run ``python -m <package> <argv>`` for each argv in one fresh interpreter (a subprocess, so that its
    modules are the commands' own); returns the printed help and which of ``watched`` got imported."""
    code = (
        "import runpy, sys\n"
        f"for argv in {argvs!r}:\n"
        f"    sys.argv = ['python -m {package}', *argv]\n"
        "    try:\n"
        f"        runpy.run_module({package!r}, run_name='__main__', alter_sys=True)\n"
        "    except SystemExit as done:\n"
        "        assert done.code in (0, None), done.code\n"
        f"print('heavy:', sorted(name for name in {watched!r} if name in sys.modules))\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=timeout, cwd=REPO)
    assert result.returncode == 0, result.stderr[-2000:]
    output, heavy = result.stdout.rsplit("heavy: ", 1)
    return output, ast.literal_eval(heavy)  # the printed list of names


def test_module_entry_point_lists_every_command_without_importing_the_stack():
    """``python -m pun_lightning --help`` lists the eight commands with a line each, and ``sweep --help``
    its options, importing neither torch nor Lightning."""
    watched = ("torch", "lightning", "timm", "numpy")
    output, heavy = help_in_a_fresh_interpreter("pun_lightning", [["--help"], ["sweep", "--help"]], watched, 60)
    lines = output.splitlines()
    for command in ("fit", "validate", "test", "predict", "select", "evaluate", "sweep", "next-view"):
        assert any(line.split()[:1] == [command] and len(line.split()) > 2 for line in lines), command
    assert "{run,status,table}" in output and heavy == []


def test_data_gen_help_loads_neither_torch_nor_healpy_nor_blender():
    """``python -m data_gen --help`` and ``generate --help`` answer from the config classes alone: the
    commands import what they run when they run (``data_gen.cli``), and ``pun_lightning.geometry`` loads
    its names on first use."""
    argvs = [["--help"], ["generate", "--help"], ["bank", "--help"]]
    output, heavy = help_in_a_fresh_interpreter(
        "data_gen", argvs, ("torch", "healpy", "bpy", "lightning", "webdataset")
    )
    assert "--render.samples" in output and "--pool_radii" in output
    assert heavy == []


def test_the_selection_commands_help_loads_neither_lightning_nor_timm_nor_wandb():
    """``select``, ``evaluate`` and ``next-view`` never train: their ``--help`` (which lists the method
    registry, so it needs torch) loads no Lightning, timm, W&B or torchmetrics; a model loads them when
    one is read (``pun_lightning.app.parts``)."""
    argvs = [["select", "--help"], ["evaluate", "--help"], ["next-view", "--help"]]
    output, heavy = help_in_a_fresh_interpreter("pun_lightning", argvs, ("lightning", "timm", "wandb", "torchmetrics"))
    assert "--methods" in output and "--captures" in output
    assert heavy == []


def test_the_geometry_package_gives_every_public_name_on_first_use():
    import pun_lightning.geometry as geometry

    for name in geometry.__all__:
        value = getattr(geometry, name)
        assert value is getattr(importlib.import_module(f"pun_lightning.geometry.{geometry._HOMES[name]}"), name)
    assert set(geometry.__all__) <= set(dir(geometry))
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        getattr(geometry, "nope")  # noqa: B009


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


def test_the_front_door_is_a_quickstart():
    """README.md: at most 150 lines, its first three commands (set-up, main job, tests) in its first 40,
    no date and no commit hash (provenance belongs to the result's study)."""
    readme = (REPO / "README.md").read_text()
    lines = readme.splitlines()
    assert len(lines) <= 150, f"README.md has {len(lines)} lines"
    commands = [number for number, line in enumerate(lines, 1) if line.startswith(("python", "python3.11"))]
    assert len(commands) >= 3 and commands[2] <= 40, f"the README's first commands are on lines {commands[:3]}"
    assert not re.search(r"\b20\d\d-\d\d-\d\d\b", readme), "README.md names a date"
    hashes = [word for word in re.findall(r"\b[0-9a-f]{7,40}\b", readme) if re.search(r"[a-f]", word)]
    assert not hashes, f"README.md names commits {hashes}"


def test_guides_are_short_and_every_study_says_how_to_reproduce_it():
    """Every guide in docs/ is at most 400 lines; every study the README or a guide links has a README
    with a command that reproduces it; no module of the three packages is longer than 600 lines."""
    for guide in sorted((REPO / "docs").glob("*.md")):
        assert len(guide.read_text().splitlines()) <= 400, f"{guide.name} is longer than 400 lines"
    texts = [(REPO / "README.md").read_text(), *(guide.read_text() for guide in (REPO / "docs").glob("*.md"))]
    quoted = {name for text in texts for name in re.findall(r"studies/([a-z_]+)/", text)}
    assert quoted, "no guide links a study"
    for name in sorted(quoted):
        study = REPO / "studies" / name / "README.md"
        assert study.is_file(), f"a guide quotes studies/{name}/ but it has no README.md"
        assert re.search(r"```bash\n(python|OMP_NUM_THREADS)", study.read_text()), f"{study} gives no command"
    for package in ("pun_lightning", "callbacks", "data_gen"):
        for module in sorted((REPO / package).rglob("*.py")):
            length = len(module.read_text().splitlines())
            assert length <= 600, f"{module.relative_to(REPO)} has {length} lines"
