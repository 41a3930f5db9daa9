"""The radiance-field scorer's settings, side by side: seconds per fit and the PSNR headroom they give.

    python studies/scorer_settings/radiance_field_settings.py [--banks data/banks/quickstart-val64] \\
        [--settings old new ...]

For every named setting (``SETTINGS``) and every validation bank (ground truth at 64 samples,
``configs/bank/quickstart_val64.yaml``), in one process, one after the other:

- ``uniform`` (the method, seed 0: a Fibonacci sphere rotated onto the shared first view) at 10 and
  20 views, and ``all-eval`` (trained on the 40 evaluation views themselves), each fitted from
  scratch and scored at the 40 evaluation views (mean per-view PSNR, the protocol's ``psnr``);
- the seconds of the 20-view fit, and of rendering the 40 evaluation views;
- ``at own views``: the 20-view fit scored at its own training views, beside all-eval (the 40-view
  fit at its own training views): the thin-object check of the hull;
- ``old`` runs the field as it was before the scorer was made faster (the module at commit
  ``OLD_COMMIT``, read with ``git show``: autograd's total variation, Adam unfused), at the settings
  the protocol used then; ``NAME@COMMIT`` runs the setting ``NAME`` with the module at ``COMMIT``
  (the same settings before and after a change of the code, in one run); every other setting runs
  the current code.

Then the floor: the 20-view fit's number of trilinear lookups with their backward pass, in a
bare loop (``radiance_field_profile.floor``). Run it on an idle machine; tune on validation objects
only. The table and the choice are in docs/avs.md.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))  # the measurements it reuses
from radiance_field_ab import module_at
from radiance_field_profile import floor

from pun_lightning.avs import radiance_field as rf
from pun_lightning.avs.backbones import backbone_settings
from pun_lightning.avs.environment import BankEnvironment
from pun_lightning.avs.methods import make_selector
from pun_lightning.avs.rollout import rollout
from pun_lightning.formats.banks import find_banks
from pun_lightning.metrics import ImageMetrics

OLD_COMMIT = "53d42b1"  # the field before the closed-form total variation and fused Adam
OLD = {"resolution": 96, "hull_resolution": 96}  # configs/avs/quickstart_protocol.yaml's radiance_field then

SH1 = {**OLD, "sh_degree": 1, "sh_step": 0.05}  # the verdict's setting (the protocol's 2026-12-18 to 2026-12-24)

#: name → RadianceFieldConfig overrides (the object's scale is filled in per bank).
SETTINGS: dict[str, dict] = {
    "old": OLD,
    "96³": OLD,
    "96³ votes 2": {**OLD, "hull_votes": 2},
    "96³ votes 3": {**OLD, "hull_votes": 3},
    "96³ 10 %": {**OLD, "hull_votes": 2, "hull_fraction": 0.1},
    "96³ sh1 w0.01": {**OLD, "sh_degree": 1, "sh_weight": 0.01},
    "96³ sh2 w0.01": {**OLD, "sh_degree": 2, "sh_weight": 0.01},
    "96³ sh2 w0.1": {**OLD, "sh_degree": 2, "sh_weight": 0.1},
    "96³ sh1 step 0.05": SH1,
    "96³ sh1 step 0.01": {**OLD, "sh_degree": 1, "sh_step": 0.01},
    # fewer lookups a fit at the protocol's setting: wider sample steps, a longer coarse stage (its samples
    # are 3× farther apart at 32³), fewer rays or steps (all fields of RadianceFieldConfig: no new revision)
    "96³ sh1 step 0.05 ratio 1.5": {**SH1, "step_ratio": 1.5},
    "96³ sh1 step 0.05 ratio 1.25": {**SH1, "step_ratio": 1.25},
    "96³ sh1 step 0.05 coarse 0.6": {**SH1, "coarse_fraction": 0.6},
    "96³ sh1 step 0.05 coarse 0.7": {**SH1, "coarse_fraction": 0.7},
    "96³ sh1 step 0.05 coarse 0.6 ratio 1.25": {**SH1, "coarse_fraction": 0.6, "step_ratio": 1.25},
    "96³ sh1 step 0.05 rays 1536": {**SH1, "rays_per_step": 1536},
    "96³ sh1 step 0.05 250 steps": {**SH1, "iterations": 250},
    "112³ sh1 step 0.05": {**SH1, "resolution": 112, "hull_resolution": 112},
    "112³": {"resolution": 112, "hull_resolution": 112},
    "128³": {"resolution": 128, "hull_resolution": 128},
}


def setting_and_commit(name: str) -> tuple[str, str]:
    """``NAME@COMMIT`` → (``NAME``, ``COMMIT``); ``old`` is ``96³`` at ``OLD_COMMIT``; a bare name runs
    this tree (commit "")."""
    setting, _, commit = ("96³@" + OLD_COMMIT if name == "old" else name).partition("@")
    return setting, commit


def psnr(field, views, metrics: ImageMetrics) -> float:
    images = field.render(views.c2w, views.intrinsics, *views.rgba.shape[1:3])
    return float(metrics(torch.from_numpy(images), torch.from_numpy(views.on_white))["psnr"].mean())


def measure(module, settings: dict, bank: Path, metrics: ImageMetrics) -> dict[str, float]:
    env = BankEnvironment(bank)
    config = backbone_settings("radiance-field", settings, env.object_scale)
    if module is not rf:  # the old module has its own config class (fewer fields)
        config = module.RadianceFieldConfig(
            **{k: v for k, v in vars(config).items() if k in module.RadianceFieldConfig.__dataclass_fields__}
        )
    backbone = module.RadianceFieldBackbone(config)
    _, uniform = rollout(env, make_selector("uniform"), 20, seed=0)
    eval_views = env.eval_views()
    out = {}
    for name, views in (("10", uniform[np.arange(10)]), ("20", uniform), ("all-eval", eval_views)):
        lookups = [0]
        # the training lookups: the active rows' (a field with an active set), the grid's with a gradient (the old code)
        active = getattr(module, "ActiveSet", None) or getattr(module, "_ActiveSet", None)  # its name before the split
        owner, attribute = (active, "lookup") if active else (module.RadianceField, "_lookup")
        original = getattr(owner, attribute)

        def counted(self, grid, points, original=original, lookups=lookups):
            lookups[0] += len(points) if isinstance(grid, str) or grid.requires_grad else 0
            return original(self, grid, points)

        setattr(owner, attribute, counted)
        start = time.perf_counter()
        try:
            field = backbone.fit(views)
        finally:
            setattr(owner, attribute, original)
        fit_s = time.perf_counter() - start
        start = time.perf_counter()
        out[name] = psnr(field, eval_views, metrics)
        if name == "20":
            out["fit_s"], out["render_s"] = fit_s, time.perf_counter() - start
            out["own 20"] = psnr(field, uniform, metrics)
            out["field"], out["lookups"] = field, lookups[0]
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--banks", type=Path, default=Path("data/banks/quickstart-val64"))
    names = str(list(SETTINGS)).replace("%", "%%")  # argparse formats a help string with %
    parser.add_argument("--settings", nargs="*", default=list(SETTINGS), help=f"of {names}")
    options = parser.parse_args()
    banks = find_banks(options.banks)
    if not banks:
        raise SystemExit(
            f"{options.banks}: no view banks; python -m data_gen bank --config configs/bank/quickstart_val64.yaml"
        )
    torch.manual_seed(0)
    metrics = ImageMetrics()
    modules = {}  # commit → the module at it
    for name in options.settings:
        setting, commit = setting_and_commit(name)
        if setting not in SETTINGS:
            raise SystemExit(f"--settings: {name!r}: no setting {setting!r} (one of {list(SETTINGS)}, or NAME@COMMIT)")
        if commit and commit not in modules:
            modules[commit] = module_at(commit)
    print(f"{len(banks)} banks: {', '.join(path.name for path in banks)}; {torch.get_num_threads()} threads\n")
    header = "| setting | fit s (20 views) | render 40 s | PSNR@10 | PSNR@20 | all-eval | all-eval − 20 | 20 − 10 |"
    print(header + "\n|" + "---|" + "---:|" * 7)
    rows, fields = {}, {}
    for name in options.settings:
        setting, commit = setting_and_commit(name)
        results = [measure(modules.get(commit, rf), SETTINGS[setting], bank, metrics) for bank in banks]
        fields[name] = (results[0].pop("field"), results[0]["lookups"])
        mean = {key: float(np.mean([r[key] for r in results])) for key in results[0] if key != "field"}
        rows[name] = results
        print(
            f"| {name} | {mean['fit_s']:.1f} | {mean['render_s']:.2f} | {mean['10']:.2f} | {mean['20']:.2f} | "
            f"{mean['all-eval']:.2f} | {mean['all-eval'] - mean['20']:+.2f} | {mean['20'] - mean['10']:+.2f} |",
            flush=True,
        )
    print("\nper object: fit s, PSNR@10, @20, all-eval; the 20-view fit at its own views")
    for name, results in rows.items():
        cells = [
            f"{bank.name}: {r['fit_s']:.1f} s, {r['10']:.2f} / {r['20']:.2f} / {r['all-eval']:.2f}, "
            f"own {r['own 20']:.2f}"
            for bank, r in zip(banks, results, strict=True)
        ]
        print(f"- {name}: " + "; ".join(cells))
    if "old" in rows:
        print(f"\nold (commit {OLD_COMMIT}) mean fit: {np.mean([r['fit_s'] for r in rows['old']]):.1f} s")
    for name, (field, lookups) in fields.items():
        steps = field.config.iterations
        print(
            f"floor of {name} on {banks[0].name} (fit {rows[name][0]['fit_s']:.1f} s): {lookups / 1e6:.1f} M "
            f"trilinear lookups with their backward pass in {steps} calls: {floor(field, lookups, steps):.2f} s"
        )


if __name__ == "__main__":
    main()
