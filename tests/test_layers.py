"""The layers import one way (docs/architecture.md), and importing the project changes no process state.

- bottom: ``pun_lightning`` itself, ``geometry``, ``metrics``, ``seeding``, ``views``, ``formats``,
  ``plots``, ``timing``. Imports only the bottom; no Lightning, bpy, timm, webdataset or W&B.
- middle, three rooms side by side: ``data_gen`` (Blender, generation), ``pun_lightning.training``
  (DataModule, UPNet) and ``pun_lightning.avs`` (selection). Each imports the bottom and itself.
- top: ``pun_lightning.app`` (commands, wiring), ``pun_lightning.__main__`` and ``callbacks``. Anything.
  The package root's own imports count as the top's: it re-exports the public API lazily, on first use.

Every import statement counts, those inside functions too (a lazy import does not hide an edge).
"""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("pun_lightning", "data_gen", "callbacks")
ROOMS = {
    "pun_lightning.training": "training",
    "pun_lightning.avs": "selection",
    "pun_lightning.app": "top",
    "pun_lightning.__main__": "top",
    "data_gen": "generation",
    "callbacks": "top",
}
MIDDLE = ("generation", "training", "selection")
#: Third-party packages the bottom layer must not need.
HEAVY = ("lightning", "pytorch_lightning", "bpy", "mathutils", "timm", "webdataset", "wandb", "jsonargparse")


def module_name(path: Path) -> str:
    parts = list(path.relative_to(REPO).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def room(module: str) -> str:
    """``bottom``, a middle room, or ``top``: the longest matching prefix of ``ROOMS``."""
    for prefix in sorted(ROOMS, key=len, reverse=True):
        if module == prefix or module.startswith(prefix + "."):
            return ROOMS[prefix]
    return "bottom"


def imports(path: Path) -> list[tuple[int, str]]:
    """(line, absolute module name) of every import in a file, nested ones included."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.append((node.lineno, node.module))
        elif isinstance(node, ast.ImportFrom):  # relative imports: resolve against the file's package
            package = module_name(path).split(".")
            base = package[: len(package) - node.level + (path.name == "__init__.py")]
            found.append((node.lineno, ".".join(base + ([node.module] if node.module else []))))
    return found


def project_files() -> list[Path]:
    return sorted(path for package in PACKAGES for path in (REPO / package).rglob("*.py"))


def violations() -> list[str]:
    problems = []
    for path in project_files():
        # the package root is the public façade: it may load the top layer's API lazily (pun_lightning.NextBestView)
        source = "top" if module_name(path) == "pun_lightning" else room(module_name(path))
        for line, target in imports(path):
            where = f"{path.relative_to(REPO)}:{line} imports {target}"
            top_level = target.split(".")[0]
            if top_level in PACKAGES:
                destination = room(target)
                if destination == "top" and source != "top":
                    problems.append(f"{where}: only the top layer may import the top ({source} → top)")
                elif source in MIDDLE and destination in MIDDLE and destination != source:
                    problems.append(f"{where}: the middle rooms do not import each other ({source} → {destination})")
                elif source == "bottom" and destination != "bottom":
                    problems.append(f"{where}: the bottom layer imports only the bottom (→ {destination})")
            elif source == "bottom" and top_level in HEAVY:
                problems.append(f"{where}: the bottom layer needs no {top_level}")
            elif top_level in ("bpy", "mathutils") and module_name(path) != "data_gen.render":
                problems.append(f"{where}: only data_gen.render imports Blender")
    return problems


def test_the_layers_import_one_way():
    assert project_files(), "no project files found"
    problems = violations()
    assert not problems, "layer violations:\n" + "\n".join(problems)


def test_the_layer_rules_catch_each_kind_of_edge(tmp_path, monkeypatch):
    """The checker itself: each forbidden edge, written into a scratch copy of the layout, is reported."""
    cases = {
        "pun_lightning/geometry/bad.py": "import lightning\n",
        "pun_lightning/views_bad.py": "from pun_lightning.avs import rollout\n",
        "pun_lightning/avs/bad.py": "def later():\n    from data_gen import render\n",
        "pun_lightning/training/bad.py": "from pun_lightning.app import cli\n",
        "data_gen/bad.py": "from pun_lightning.training import upnet\n",
        "pun_lightning/avs/blender.py": "import bpy\n",
    }
    for relative, text in cases.items():
        (tmp_path / relative).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / relative).write_text(text)
    (tmp_path / "callbacks").mkdir()
    (tmp_path / "callbacks" / "fine.py").write_text("from data_gen import render\nfrom pun_lightning.app import cli\n")
    monkeypatch.setattr(sys.modules[__name__], "REPO", tmp_path)
    reported = {problem.split(":")[0] for problem in violations()}
    assert reported == set(cases)


#: Modules whose import once changed process state (an environment variable, matplotlib's backend), and the
#: entry points, which must import without bpy (only a Blender environment or renderer loads it).
WATCHED = ("data_gen", "data_gen.generate", "pun_lightning.plots", "callbacks", "pun_lightning.app.evaluate",
           "pun_lightning.app.cli", "pun_lightning.app.train", "data_gen.cli")  # fmt: skip


def test_importing_changes_no_process_state_and_loads_no_blender(tmp_path):
    """No environment variable set, no matplotlib backend chosen, no pyplot or bpy loaded by an import, from
    a folder outside the repository (the packages are installed; resources come from the package).

    The third-party stack is imported first, so that what it does on import (torch sets
    ``TORCHINDUCTOR_CACHE_DIR``) is not charged to the project; then each module in turn."""
    code = (
        "import importlib, os, sys, torch, lightning, timm, webdataset, matplotlib\n"
        f"for module in {WATCHED!r}:\n"
        "    before = dict(os.environ); backend = matplotlib.rcParams._get_backend_or_none()\n"
        "    pyplot = 'matplotlib.pyplot' in sys.modules\n"
        "    importlib.import_module(module)\n"
        "    assert dict(os.environ) == before, (module, sorted(set(os.environ.items()) ^ set(before.items())))\n"
        "    assert ('matplotlib.pyplot' in sys.modules) == pyplot, (module, 'imported pyplot')\n"
        "    assert matplotlib.rcParams._get_backend_or_none() == backend, (module, matplotlib.rcParams['backend'])\n"
        "    assert 'bpy' not in sys.modules, (module, 'imported bpy')\n"
        "import pun_lightning.geometry\n"
        "print(pun_lightning.geometry.load_eval_poses().c2w.shape)\n"
    )
    unset = ("OMP_WAIT_POLICY", "MPLBACKEND", "PYTHONPATH")
    env = {key: value for key, value in os.environ.items() if key not in unset}
    result = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True,
                            timeout=120)  # fmt: skip
    assert result.returncode == 0, result.stderr[-2000:]
    assert "(40, 4, 4)" in result.stdout
