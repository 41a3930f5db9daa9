"""The radiance field at a commit against the working tree's: seconds per 20-view fit, interleaved.

    python benchmarks/radiance_field_ab.py --commit e6b5912 [--bank data/banks/quickstart-val64/<object>]
        [--repeats 3] [--set sh_degree=1 sh_step=0.05]

Fits the same 20 views (``fibonacci_sphere(20)``) of one bank at the verdict's scorer settings
(``configs/avs/quickstart_verdict.yaml``'s ``radiance_field``, with ``--set`` over them), with the
field's module at ``--commit`` (read with ``git show``) and with this tree's, alternately, and prints
each fit's wall and CPU seconds (and those of rendering the 40 evaluation views after it, as a
verdict cell does), the medians and their ratio. Interleaving puts the machine's drift
(other jobs, a slower day) on both sides; the CPU time is the steadier figure at one thread
(``OMP_NUM_THREADS=1``). It also says whether the two fits' grids and renders are the same to the bit.
"""

from __future__ import annotations

import argparse
import importlib.util
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import torch
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
from radiance_field_profile import import_fused_adam

from pun_lightning.avs import radiance_field as rf
from pun_lightning.avs.backbones import backbone_settings
from pun_lightning.avs.environment import BankEnvironment
from pun_lightning.formats.banks import find_banks
from pun_lightning.geometry import fibonacci_sphere

VERDICT = Path("configs/avs/quickstart_verdict.yaml")  # its radiance_field: the scorer settings compared


def module_at(commit: str):
    """The radiance-field module at ``commit``, imported under another name (a commit before the
    module became the ``radiance_field/`` package: its one file is what this reads)."""
    source = subprocess.run(
        ["git", "show", f"{commit}:pun_lightning/avs/radiance_field.py"], check=True, capture_output=True, text=True
    ).stdout
    path = Path(tempfile.mkdtemp()) / f"radiance_field_{commit}.py"
    path.write_text(source)
    spec = importlib.util.spec_from_file_location(f"radiance_field_{commit}", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--commit", required=True, help="the field's module at this commit is the baseline")
    parser.add_argument(
        "--bank", type=Path, default=None, help="a view bank (default: the first quickstart-val64 bank)"
    )
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE", help="radiance_field settings (YAML)")
    options = parser.parse_args()
    bank = options.bank or find_banks(Path("data/banks/quickstart-val64"))[0]
    overrides = {k: yaml.safe_load(v) for k, _, v in (item.partition("=") for item in options.set)}
    settings = {**yaml.safe_load(VERDICT.read_text())["radiance_field"], **overrides}
    baseline = module_at(options.commit)
    import_fused_adam()
    env = BankEnvironment(bank)
    views = env.observe(fibonacci_sphere(20))
    config = backbone_settings("radiance-field", settings, env.object_scale)
    fields = baseline.RadianceFieldConfig.__dataclass_fields__
    sides = {
        options.commit: (
            baseline,
            baseline.RadianceFieldConfig(**{k: v for k, v in vars(config).items() if k in fields}),
        ),
        "this tree": (rf, config),
    }
    seconds: dict[str, list[tuple[float, float]]] = {name: [] for name in sides}
    render_seconds: dict[str, list[tuple[float, float]]] = {name: [] for name in sides}
    grids, images = {}, {}
    eval_views = env.eval_views()
    print(f"{env.name}: 20 views, {settings}, {torch.get_num_threads()} threads")
    for repeat in range(options.repeats):
        for name, (module, side_config) in sides.items():
            torch.manual_seed(0)
            wall, cpu = time.perf_counter(), time.process_time()
            field = module.RadianceFieldBackbone(side_config).fit(views)
            seconds[name].append((time.perf_counter() - wall, time.process_time() - cpu))
            grids[name] = field.grid.detach()
            wall, cpu = time.perf_counter(), time.process_time()
            images[name] = field.render(eval_views.c2w, eval_views.intrinsics, *eval_views.rgba.shape[1:3])
            render_seconds[name].append((time.perf_counter() - wall, time.process_time() - cpu))
            print(
                f"  {repeat + 1} {name}: fit wall {seconds[name][-1][0]:.2f} s, CPU {seconds[name][-1][1]:.2f} s; "
                f"render 40 views CPU {render_seconds[name][-1][1]:.2f} s",
                flush=True,
            )
    for label, table in (("fit", seconds), ("render 40 views", render_seconds)):
        medians = {name: [statistics.median(s[i] for s in values) for i in (0, 1)] for name, values in table.items()}
        for name, (wall, cpu) in medians.items():
            print(f"{label}, {name}: median wall {wall:.2f} s, CPU {cpu:.2f} s")
        (old_wall, old_cpu), (new_wall, new_cpu) = medians.values()
        print(f"{label}, this tree / {options.commit}: wall {new_wall / old_wall:.2f}×, CPU {new_cpu / old_cpu:.2f}×")
    old_grid, new_grid = grids.values()
    same = old_grid.shape == new_grid.shape and torch.equal(old_grid, new_grid)
    old_image, new_image = images.values()
    same = same and bool((old_image == new_image).all())
    print(f"the grids and renders are {'the same to the bit' if same else 'different'}")


if __name__ == "__main__":
    main()
