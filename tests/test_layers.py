"""The layers import one way (docs/architecture.md), and importing the project changes no process state.

- bottom: ``pun_lightning`` itself, ``geometry``, ``metrics``, ``seeding``, ``views``, ``formats``,
  ``plots``, ``timing``. Imports only the bottom; no Lightning, bpy, timm, webdataset or W&B.
- middle, three rooms side by side: ``data_gen`` (Blender, generation), ``pun_lightning.training``
  (DataModule, UPNet) and ``pun_lightning.avs`` (selection). Each imports the bottom and itself.
- top: ``pun_lightning.app`` (commands, wiring), ``pun_lightning.__main__`` and ``callbacks``. Anything.
  The package root's own imports count as the top's: it re-exports the public API lazily, on first use.

Every import statement counts, those inside functions too (a lazy import does not hide an edge);
``from X import Y`` is the edge to ``X.Y`` when that is a module. The package root counts as the top
as a destination too: it reaches the top's API. Class paths that configs name (``configs/**/*.yaml``:
a data config's ``synthesizer``, loaded by generation; ``class_path`` entries, loaded by the top) are
edges of their loader. No two modules import each other, directly or in a loop.
"""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

import yaml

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


def is_module(name: str) -> bool:
    """Whether ``name`` is a module or package of the project (under ``REPO``)."""
    path = REPO.joinpath(*name.split("."))
    return path.with_suffix(".py").is_file() or (path / "__init__.py").is_file()


def imports(path: Path) -> list[tuple[int, str]]:
    """(line, absolute module name) of every import in a file, nested ones included; ``from X import Y``
    gives ``X.Y`` when that is a project module, else ``X``."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0:
                base = node.module or ""
            else:  # relative imports: resolve against the file's package
                package = module_name(path).split(".")
                parent = package[: len(package) - node.level + (path.name == "__init__.py")]
                base = ".".join(parent + ([node.module] if node.module else []))
            for alias in node.names:
                target = f"{base}.{alias.name}"
                found.append((node.lineno, target if is_module(target) else base))
    return found


def config_class_paths() -> list[tuple[str, str, str]]:
    """(config file:key, class path, the room that loads it) for every class path the configs name."""
    found = []

    def walk(node, where: str, key: str = "") -> None:
        if isinstance(node, dict):
            for name, value in node.items():
                if name == "class_path" and isinstance(value, str):
                    found.append((f"{where}:{key}", value, "top"))  # LightningCLI, in pun_lightning.app
                elif name == "synthesizer" and isinstance(value, str):
                    found.append((f"{where}:{key}{name}", value, "generation"))  # data_gen.generate
                else:
                    walk(value, where, f"{key}{name}.")
        elif isinstance(node, list):
            for index, value in enumerate(node):
                walk(value, where, f"{key}{index}.")

    for path in sorted((REPO / "configs").rglob("*.yaml")):
        walk(yaml.safe_load(path.read_text()), str(path.relative_to(REPO)))
    return found


def project_files() -> list[Path]:
    return sorted(path for package in PACKAGES for path in (REPO / package).rglob("*.py"))


def edge_problem(source: str, target: str) -> str | None:
    """Why an edge from room ``source`` to module ``target`` breaks the layers (None: it does not)."""
    top_level = target.split(".")[0]
    if top_level in PACKAGES:
        destination = "top" if target == "pun_lightning" else room(target)  # the root reaches the top's API
        if destination == "top" and source != "top":
            return f"only the top layer may import the top ({source} → top)"
        if source in MIDDLE and destination in MIDDLE and destination != source:
            return f"the middle rooms do not import each other ({source} → {destination})"
        if source == "bottom" and destination != "bottom":
            return f"the bottom layer imports only the bottom (→ {destination})"
    elif source == "bottom" and top_level in HEAVY:
        return f"the bottom layer needs no {top_level}"
    return None


def violations() -> list[str]:
    problems = []
    for path in project_files():
        # the package root is the public façade: it may load the top layer's API lazily (pun_lightning.NextBestView)
        source = "top" if module_name(path) == "pun_lightning" else room(module_name(path))
        for line, target in imports(path):
            where = f"{path.relative_to(REPO)}:{line} imports {target}"
            problem = edge_problem(source, target)
            blender = target.split(".")[0] in ("bpy", "mathutils")
            if problem is None and blender and module_name(path) != "data_gen.render":
                problem = "only data_gen.render imports Blender"
            if problem is None and target == "matplotlib.pyplot":  # pyplot picks a backend: figures are Figures
                problem = "no module imports pyplot (pun_lightning.plots makes matplotlib.figure.Figure objects)"
            if problem:
                problems.append(f"{where}: {problem}")
    for where, class_path, loader in config_class_paths():
        module = class_path.rpartition(".")[0]
        problem = edge_problem(loader, module)
        if problem:
            problems.append(f"{where} names {class_path}: {problem}")
    return problems


def import_cycles() -> list[list[str]]:
    """The loops of the project's module graph (Tarjan's strongly connected components of two or more
    modules, and modules that import themselves)."""
    graph = {module_name(path): {t for _, t in imports(path) if t.split(".")[0] in PACKAGES and is_module(t)}
             for path in project_files()}  # fmt: skip
    index, low, stack, on_stack, cycles = {}, {}, [], set(), []

    def visit(node):
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for nxt in sorted(graph.get(node, ())):
            if nxt not in index:
                visit(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in on_stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1 or node in graph.get(node, ()):
                cycles.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return cycles


def test_the_layers_import_one_way():
    assert project_files(), "no project files found"
    problems = violations()
    assert not problems, "layer violations:\n" + "\n".join(problems)


def test_no_two_modules_import_each_other():
    cycles = import_cycles()
    assert not cycles, "import loops:\n" + "\n".join(" ↔ ".join(cycle) for cycle in cycles)


def test_the_layer_rules_catch_each_kind_of_edge(tmp_path, monkeypatch):
    """The checker itself: each forbidden edge, written into a scratch copy of the layout, is reported."""
    cases = {
        "pun_lightning/geometry/bad.py": "import lightning\n",
        "pun_lightning/views_bad.py": "from pun_lightning.avs import rollout\n",
        "pun_lightning/avs/bad.py": "def later():\n    from data_gen import render\n",
        "pun_lightning/training/bad.py": "from pun_lightning.app import cli\n",
        "data_gen/bad.py": "from pun_lightning.training import upnet\n",
        "pun_lightning/avs/blender.py": "import bpy\n",
        # ``from X import Y`` is the edge to the module X.Y (it was recorded as X, the bottom)
        "pun_lightning/avs/from_root.py": "from pun_lightning import app\n",
        # the package root reaches the top (its lazy façade): a middle room may not import it
        "data_gen/version.py": "import pun_lightning\n",
        # a class path a data config names is loaded by generation: it may not be the top's
        "configs/data/bad.yaml": "synthesizer: pun_lightning.app.synth.Synth\n",
        "pun_lightning/plots_bad.py": "import matplotlib.pyplot as plt\n",
    }
    for relative, text in cases.items():
        (tmp_path / relative).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / relative).write_text(text)
    for package in ("pun_lightning", "pun_lightning/app", "pun_lightning/avs", "data_gen"):
        (tmp_path / package).mkdir(parents=True, exist_ok=True)
        (tmp_path / package / "__init__.py").touch()
    (tmp_path / "pun_lightning" / "app" / "synth.py").write_text("class Synth: ...\n")
    (tmp_path / "callbacks").mkdir()
    (tmp_path / "callbacks" / "fine.py").write_text("from data_gen import render\nfrom pun_lightning.app import cli\n")
    (tmp_path / "configs" / "fit.yaml").write_text("trainer:\n  callbacks:\n  - class_path: callbacks.fine.X\n")
    monkeypatch.setattr(sys.modules[__name__], "REPO", tmp_path)
    reported = {problem.split(":")[0] for problem in violations()}
    assert reported == set(cases)
    assert not import_cycles()
    (tmp_path / "pun_lightning" / "avs" / "a.py").write_text("from pun_lightning.avs import b\n")
    (tmp_path / "pun_lightning" / "avs" / "b.py").write_text("def later():\n    import pun_lightning.avs.a\n")
    assert import_cycles() == [["pun_lightning.avs.a", "pun_lightning.avs.b"]]


#: Modules not imported by the side-effect check: the renderer is the one importer of bpy, by design.
IMPORTS_BLENDER = ("data_gen.render",)


def side_effects(modules: list[str], cwd: Path, pythonpath: str | None = None) -> list[str]:
    """What importing each of ``modules`` in turn changes in a fresh interpreter: an environment variable,
    matplotlib's backend, bpy loaded (one line per module that changes something). (Lightning itself
    imports pyplot, so that a module imports it is checked statically, in ``violations``.)

    The third-party stack is imported first, so that what it does on import (torch sets
    ``TORCHINDUCTOR_CACHE_DIR``) is not charged to the project."""
    code = (
        "import importlib, os, sys, torch, lightning, timm, webdataset, matplotlib\n"
        f"for module in {modules!r}:\n"
        "    before = dict(os.environ); backend = matplotlib.rcParams._get_backend_or_none()\n"
        "    importlib.import_module(module)\n"
        "    changed = sorted(set(os.environ.items()) ^ set(before.items()))\n"
        "    if changed: print(module, 'changed the environment', changed)\n"
        "    if matplotlib.rcParams._get_backend_or_none() != backend: print(module, 'chose a backend')\n"
        "    if 'bpy' in sys.modules: print(module, 'imported bpy'); break\n"
        "import pun_lightning.geometry\n"
        "print('eval poses', pun_lightning.geometry.load_eval_poses().c2w.shape)\n"
    )
    unset = ("OMP_WAIT_POLICY", "MPLBACKEND", "PYTHONPATH")
    env = {key: value for key, value in os.environ.items() if key not in unset}
    if pythonpath is not None:
        env["PYTHONPATH"] = pythonpath
    result = subprocess.run([sys.executable, "-c", code], cwd=cwd, env=env, capture_output=True, text=True,
                            timeout=300)  # fmt: skip
    assert result.returncode == 0, result.stderr[-2000:]
    assert "eval poses (40, 4, 4)" in result.stdout
    return [line for line in result.stdout.splitlines() if not line.startswith("eval poses")]


def test_importing_any_module_changes_no_process_state_and_loads_no_blender(tmp_path):
    """Every module of the project, imported from a folder outside the repository (the packages are
    installed; resources come from the package), sets no environment variable, chooses no matplotlib
    backend and does not load bpy. The same interpreter then imports three scratch modules, two of
    which set state, to show that the check catches them (one subprocess: the third-party stack it
    imports first costs seconds)."""
    modules = [module_name(path) for path in project_files()]
    modules = [module for module in modules if module not in IMPORTS_BLENDER and not module.endswith("__main__")]
    assert len(modules) > 70 and "pun_lightning.app.evaluate" in modules
    (tmp_path / "scratch").mkdir()
    (tmp_path / "scratch" / "__init__.py").touch()
    (tmp_path / "scratch" / "quiet.py").write_text("import numpy\n")
    (tmp_path / "scratch" / "noisy.py").write_text("import os\nos.environ['PUN_SCRATCH'] = '1'\n")
    (tmp_path / "scratch" / "plots.py").write_text("import matplotlib\nmatplotlib.use('agg')\n")
    scratch = ["scratch.quiet", "scratch.noisy", "scratch.plots"]
    found = side_effects(modules + scratch, tmp_path, pythonpath=str(tmp_path))
    assert [line.split()[0] for line in found] == ["scratch.noisy", "scratch.plots"], found
