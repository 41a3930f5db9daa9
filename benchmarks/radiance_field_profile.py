"""Where one protocol fit of the radiance field spends its time (issue: the scorer twice as fast).

    python benchmarks/radiance_field_profile.py [--bank data/banks/quickstart-val/<object>] [--views 20]

One fit from scratch at the protocol's settings (``configs/avs/quickstart_protocol.yaml``: 96³, 300
steps) on ``--views`` uniform views of a bank, then the 40 evaluation views rendered, with each phase
timed by wrapping the field's own functions (wall clock, torch's threads included):

- ``hull``: carving the visual hull from the views' masks, and the rays' spans through it;
- ``sampling``: placing the samples along the rays, inside the hull (``RadianceField._samples``);
- ``active set``: finding the voxels that training updates (``ActiveSet``), once per stage;
- ``lookup``: the trilinear lookups of density and colour (forward; ``radiance_field.trilinear``);
- ``composite``: the rest of ``render_rays`` (softplus, transmittance, colour, segment sums);
- ``backward``: ``loss.backward()`` (every forward op's gradient, the lookups' included);
- ``optimizer``: Adam's step;
- ``total variation``: the closed-form gradient of the smoothness term, over the active voxels;
- ``other``: the rest of the fit (the loss, total variation, pruning, upsampling, checks);
- ``render eval``: the 40 evaluation views at their size, after the fit.

Beside them it prints the floor: the same number of trilinear lookups of the same grid, with
their backward pass, in a bare loop, and the same loop with ``F.grid_sample`` and with the corner
rows gathered by advanced indexing (``table[index]``, what ``radiance_field.take_rows`` replaced).
Run it on an idle machine: the shares are what the next optimisation should take on.
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import functools
import time
from pathlib import Path

import torch
import torch.nn.functional as F
import yaml

from pun_lightning.avs import radiance_field as rf
from pun_lightning.avs.backbones import backbone_settings
from pun_lightning.avs.environment import BankEnvironment
from pun_lightning.formats.banks import find_banks
from pun_lightning.geometry import fibonacci_sphere
from pun_lightning.metrics import ImageMetrics

PROTOCOL = {"resolution": 96, "hull_resolution": 96}  # configs/avs/quickstart_protocol.yaml's radiance_field


class Phases:
    """Seconds per phase, from wrapped functions; nested phases are charged to the innermost."""

    def __init__(self) -> None:
        self.stage = "fit"  # the phases of the fit and of the evaluation render are kept apart
        self.seconds: dict[str, float] = collections.defaultdict(float)
        self.calls: dict[str, int] = collections.defaultdict(int)
        self.lookups = 0  # points looked up in training
        self.stages: list[str] = []  # the blocks and active sets of the fit's stages
        self._stack: list[list[float]] = []

    @contextlib.contextmanager
    def phase(self, name: str):
        self._stack.append([0.0])
        start = time.perf_counter()
        try:
            yield
        finally:
            spent = time.perf_counter() - start
            inner = self._stack.pop()[0]
            self.seconds[f"{self.stage}: {name}"] += spent - inner
            self.calls[f"{self.stage}: {name}"] += 1
            if self._stack:
                self._stack[-1][0] += spent

    def wrap(self, owner, attribute: str, name: str) -> None:
        original = getattr(owner, attribute)

        @functools.wraps(original)
        def timed(*args, **kwargs):
            with self.phase(name):
                return original(*args, **kwargs)

        setattr(owner, attribute, timed)


def import_fused_adam() -> None:
    """A process's first fused Adam imports torch._dynamo (about 2 s here): once per process, not a fit's
    cost, so the benchmarks pay it before they time a fit."""
    torch.optim.Adam([torch.zeros(1, requires_grad=True)], fused=True)


def profile_fit(bank: Path, views: int, settings: dict) -> tuple[Phases, float, float, rf.RadianceField]:
    env = BankEnvironment(bank)
    chosen = env.observe(fibonacci_sphere(views))
    config = backbone_settings("radiance-field", settings, env.object_scale)
    phases = Phases()
    active_lookup = rf.ActiveSet.lookup

    def counted_lookup(self, name, points):
        phases.lookups += len(points)
        with phases.phase("lookup"):
            return active_lookup(self, name, points)

    rf.ActiveSet.lookup = counted_lookup
    active_init = rf.ActiveSet.__init__

    def recorded_init(self, field, voxels):  # each stage's block and active voxels, as shares of its lattice
        active_init(self, field, voxels)
        lattice, block = field.resolution**3, field.grid[0, 0].numel()
        phases.stages.append(
            f"{field.resolution}³: block {tuple(field.grid.shape[2:])} ({block / lattice:.0%} of the lattice), "
            f"active voxels {len(self.index) / lattice:.1%} of it"
        )

    rf.ActiveSet.__init__ = recorded_init
    phases.wrap(rf.RadianceField, "_lookup", "lookup")
    phases.wrap(rf.ActiveSet, "total_variation_grad", "total variation")
    phases.wrap(rf.ActiveSet, "__init__", "active set")
    phases.wrap(rf, "active_voxels", "active set")
    phases.wrap(rf, "carve_hull", "hull")
    phases.wrap(rf.RadianceField, "ray_spans", "hull")
    phases.wrap(rf.RadianceField, "_samples", "sampling")
    phases.wrap(rf.RadianceField, "render_rays", "composite")
    phases.wrap(torch.Tensor, "backward", "backward")
    phases.wrap(torch.optim.Adam, "step", "optimizer")
    start = time.perf_counter()
    with phases.phase("other"):
        field = rf.RadianceFieldBackbone(config).fit(chosen)
    fit_s = time.perf_counter() - start
    eval_views = env.eval_views()
    phases.stage = "render 40 views"
    start = time.perf_counter()
    with phases.phase("other"), torch.no_grad():
        images = field.render(eval_views.c2w, eval_views.intrinsics, *eval_views.rgba.shape[1:3])
    render_s = time.perf_counter() - start
    psnr = float(ImageMetrics()(torch.from_numpy(images), torch.from_numpy(eval_views.on_white))["psnr"].mean())
    print(
        f"{env.name}: {views} views, {config.resolution}³ ({config.coarse_resolution}³ coarse), "
        f"{config.iterations} steps: fit {fit_s:.2f} s, render 40 views {render_s:.2f} s, PSNR {psnr:.2f} dB"
    )
    print("trained on: " + "; ".join(phases.stages))
    return phases, fit_s, render_s, field


def grid_sample_floor(field: rf.RadianceField, lookups: int, steps: int) -> float:
    """``floor`` with ``F.grid_sample`` (what the field looked up with before ``rf.trilinear``), on the
    same grid and as many points: the baseline of the lookups, in the same process."""
    grid = field.grid.detach().contiguous().requires_grad_(True)
    per_step = max(1, lookups // max(1, steps))
    points = torch.rand((1, per_step, 1, 1, 3), generator=torch.Generator().manual_seed(0)) * 2 - 1
    start = time.perf_counter()
    for _ in range(steps):
        F.grid_sample(grid, points, align_corners=True, padding_mode="border").sum().backward()
    return time.perf_counter() - start


def floor(field: rf.RadianceField, lookups: int, steps: int) -> float:
    """Seconds of ``lookups`` trilinear lookups of the field's final grid with their backward pass,
    spread over ``steps`` calls as in training: the least a fit's lookups can cost here. The
    lookups are the field's own (``rf.Trilinear`` on the rows of its block), at random points."""
    size = field.grid.shape[2:]
    table = (
        rf.channels_table(field.grid.detach().contiguous(memory_format=torch.channels_last_3d))
        .clone()
        .requires_grad_(True)
    )
    per_step = max(1, lookups // max(1, steps))
    extent = torch.tensor([size[2] - 1, size[1] - 1, size[0] - 1], dtype=torch.float32)
    points = torch.rand((per_step, 3), generator=torch.Generator().manual_seed(0)) * extent
    start = time.perf_counter()
    for _ in range(steps):
        rf.Trilinear.apply(table, *rf.corners(points, size)).sum().backward()
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bank", type=Path, default=None, help="a view bank (default: the first quickstart val bank)")
    parser.add_argument("--views", type=int, default=20)
    parser.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE",
                        help="radiance_field settings over the protocol's (YAML values), e.g. sh_degree=1")  # fmt: skip
    options = parser.parse_args()
    overrides = {key: yaml.safe_load(value) for key, _, value in (item.partition("=") for item in options.set)}
    bank = options.bank or find_banks(Path("data/banks/quickstart-val"))[0]
    torch.manual_seed(0)
    import_fused_adam()
    phases, fit_s, render_s, field = profile_fit(bank, options.views, {**PROTOCOL, **overrides})
    steps = phases.calls["fit: optimizer"]
    total = fit_s + render_s
    print("\n| phase | seconds | share of fit + render | calls |\n|---|---:|---:|---:|")
    for name in sorted(phases.seconds, key=lambda key: (not key.startswith("fit"), key)):
        seconds = phases.seconds[name]
        print(f"| {name} | {seconds:.2f} | {seconds / total:.0%} | {phases.calls[name]} |")
    bare = floor(field, phases.lookups, steps)
    baseline = grid_sample_floor(field, phases.lookups, steps)
    take_rows = rf.take_rows  # the same loop with the corner rows gathered by advanced indexing, as before
    gathering = (rf.sampling, rf.field)  # the modules that call it
    for module in gathering:
        module.take_rows = lambda table, index: table[index]
    try:
        indexed = floor(field, phases.lookups, steps)
    finally:
        for module in gathering:
            module.take_rows = take_rows
    print(
        f"\nfloor: {phases.lookups / 1e6:.1f} M trilinear lookups with their backward pass in {steps} calls: "
        f"{bare:.2f} s, {fit_s / bare:.1f}× less than the fit ({torch.get_num_threads()} threads); the same "
        f"with F.grid_sample: {baseline:.2f} s ({baseline / bare:.1f}× the trilinear lookups); with the corner rows "
        f"gathered by advanced indexing (table[index]) instead of index_select: {indexed:.2f} s ({indexed / bare:.1f}×)"
    )


if __name__ == "__main__":
    main()
