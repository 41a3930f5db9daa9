"""The instrument, old beside new, on the validation objects: can it tell good view sets apart?

    python -m data_gen bank --config configs/bank/quickstart_val_verdict.yaml      # the old candidates (4 samples)
    python -m data_gen bank --config configs/bank/quickstart_val_instrument.yaml   # the new ones (32 samples)
    python benchmarks/instrument.py [--objects 5] [--threads 2]

An instrument is the candidates' renders plus the radiance field's settings. For each of the first
``--objects`` validation objects (in name order, as banks are found) and each instrument, at 20 views:

- **training poses**: the field fitted on ``uniform``'s 20 views, scored at those views themselves
  (how closely it fits what it was given; the bar is 35 dB);
- **eval**: the same field at the 40 evaluation views (the 64-sample ground truth of both banks);
- **fit s**, **fit cpu s**: the wall and the CPU seconds of that fit, in this process (the bar: at most
  3× the old one; objects are measured under every instrument in turn, so both share the machine's load);
- **field seeds**: the spread (standard deviation) of the eval PSNR over three field seeds of the
  same views; **render seed**: |Δ| when the 20 views are rendered again under another Cycles seed
  (rendered here with Blender, at the instrument's candidate samples); **rotations**: the standard
  deviation over the 8 rotations of the lattice (``uniform-rotation`` seeds 0-7). The bar: the
  instrument's noise at most half the rotations' spread;
- **all-eval − uniform**: the field trained on the 40 evaluation poses rendered like the candidates
  (not the clean ground truth, whose cleaner pixels would flatter it), minus ``uniform``'s 20 views
  (the bar: 3 dB; the paper's NeRF: 5.3).

And, for the new parts of the instrument (studies/instrument, section 4), of the same fields:

- **eval masked**: ``eval`` over the union of the true and rendered silhouettes
  (``pun_lightning.metrics.masked_psnr``; the whole frame is mostly white);
- **holdout**, **holdout masked**: the same field at the bank's held-out grid of 48 views
  (``geometry.holdout_c2w``: the object's own rotated lattice, which no set can align with);
- **5 views**, **10 views**: ``uniform``'s first 5 and 10 views fitted alone, at the evaluation views;
- **rotations holdout**, **all-eval − uniform holdout**: ``rotations`` and ``all-eval − uniform`` at
  the held-out grid (all-eval trains on the 40 reference poses: there it is scored on views it never saw).

It prints one row per object and instrument, then the means and the bars. Validation objects only.
The banks need their held-out grids (the bank configs' ``holdout_views: 48``; the bank command renders
only what is missing).
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np
import torch

from data_gen.bank import read_data_config
from data_gen.plan import plan_chunks
from data_gen.render import BlenderRenderer
from pun_lightning.avs.environment import BankEnvironment
from pun_lightning.avs.methods import make_selector
from pun_lightning.avs.radiance_field import RadianceFieldBackbone, RadianceFieldConfig
from pun_lightning.avs.rollout import rollout
from pun_lightning.formats.banks import find_banks
from pun_lightning.metrics import masked_psnr
from pun_lightning.views import Views

REPO = Path(__file__).resolve().parents[1]
#: The first verdict's field (configs/avs/quickstart_verdict.yaml) and the new instrument's.
OLD = {"resolution": 96, "hull_resolution": 96, "sh_degree": 1, "sh_step": 0.05}
NEW = {**OLD, "sh_step": 0.2, "iterations": 600, "lr_final": 0.03}
VIEWS = 20


HOLDOUT = 48


def _psnr(images: np.ndarray, truth: np.ndarray) -> float:
    return float(np.mean(-10 * np.log10(((images - truth) ** 2).reshape(len(images), -1).mean(axis=1))))


def _at(field, views: Views) -> tuple[float, float]:
    """The field's PSNR at ``views`` over the whole frame and over the silhouettes' union."""
    images = field.render(views.c2w, views.intrinsics, *views.rgba.shape[1:3])
    truth = views.on_white
    masked = masked_psnr(torch.from_numpy(images), torch.from_numpy(truth), torch.from_numpy(views.rgba[..., 3]))
    return _psnr(images, truth), float(np.nanmean(masked.numpy()))


def _fit(settings: dict, env: BankEnvironment, views: Views, seed: int = 0) -> tuple[object, float, float]:
    """The field of ``views``, the wall seconds of its fit and its CPU seconds (all threads of this process:
    on a shared machine the CPU seconds are the comparable figure)."""
    config = RadianceFieldConfig(**settings, object_scale=env.object_scale, seed=seed)
    clock, cpu = time.perf_counter(), time.process_time()
    field = RadianceFieldBackbone(config).fit(views)
    return field, time.perf_counter() - clock, time.process_time() - cpu


def _eval_psnr(field, env: BankEnvironment) -> float:
    truth = env.eval_views()
    return _psnr(field.render(truth.c2w, truth.intrinsics, *truth.rgba.shape[1:3]), truth.on_white)


def _plan(env: BankEnvironment, method: str, seed: int) -> Views:
    return rollout(env, make_selector(method), VIEWS, seed, 16)[1]


def _rendered(renderer: BlenderRenderer, c2w: np.ndarray, samples: int, seed: int) -> Views:
    return renderer.render(c2w, seed=seed, samples=samples)


def measure(env: BankEnvironment, settings: dict, renderer: BlenderRenderer, samples: int) -> dict[str, float]:
    """One object under one instrument (the module docstring's columns)."""
    uniform = _plan(env, "uniform", 0)
    holdout = env.holdout_views(HOLDOUT)
    field, fit_s, fit_cpu_s = _fit(settings, env, uniform)
    height, width = uniform.rgba.shape[1:3]
    row = {"train": _psnr(field.render(uniform.c2w, uniform.intrinsics, height, width), uniform.on_white),
           "fit_s": fit_s, "fit_cpu_s": fit_cpu_s}  # fmt: skip
    row["eval"], row["eval_masked"] = _at(field, env.eval_views())
    row["holdout"], row["holdout_masked"] = _at(field, holdout)
    for k in (5, 10):
        row[f"views_{k}"] = _eval_psnr(_fit(settings, env, uniform[np.arange(k)])[0], env)
    seeds = [row["eval"]] + [_eval_psnr(_fit(settings, env, uniform, seed)[0], env) for seed in (1, 2)]
    row["field_seeds"] = float(np.std(seeds, ddof=1))
    again = _rendered(renderer, uniform.c2w, samples, seed=1)
    row["render_seed"] = abs(_eval_psnr(_fit(settings, env, again)[0], env) - row["eval"])
    fields = [_fit(settings, env, _plan(env, "uniform-rotation", seed))[0] for seed in range(8)]
    rotations = [_eval_psnr(rotated, env) for rotated in fields]
    row["rotations"] = float(np.std(rotations, ddof=1))
    row["rotations_best_minus_mean"] = float(np.max(rotations) - np.mean(rotations))
    row["rotations_holdout"] = float(np.std([_at(rotated, holdout)[0] for rotated in fields], ddof=1))
    all_eval = _fit(settings, env, _rendered(renderer, env.eval_views().c2w, samples, seed=0))[0]
    row["all_eval_minus_uniform"] = _eval_psnr(all_eval, env) - row["eval"]
    row["all_eval_minus_uniform_holdout"] = _at(all_eval, holdout)[0] - row["holdout"]
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", type=int, default=5)
    parser.add_argument("--start", type=int, default=0, help="skip the first START objects (to extend a run)")
    parser.add_argument("--old-banks", default="data/banks/quickstart-val-verdict")
    parser.add_argument("--new-banks", default="data/banks/quickstart-val-instrument")
    parser.add_argument("--data-config", default=str(REPO / "configs" / "data" / "quickstart.yaml"))
    parser.add_argument("--threads", type=int, default=2, help="torch threads (the fit times depend on it)")
    parser.add_argument("--instruments", default="old,new", help="which to measure, in this order")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    data = read_data_config(args.data_config)
    refs = {ref.name: ref for chunk in plan_chunks(data) if chunk.split == "val" for ref in chunk.refs}
    instruments = [("old", args.old_banks, OLD, data.render.samples), ("new", args.new_banks, NEW, 32)]
    instruments = [item for item in instruments if item[0] in args.instruments.split(",")]
    columns = ("train", "eval", "fit_s", "fit_cpu_s", "field_seeds", "render_seed", "rotations",
               "rotations_best_minus_mean", "all_eval_minus_uniform", "eval_masked", "holdout", "holdout_masked",
               "views_5", "views_10", "rotations_holdout", "all_eval_minus_uniform_holdout")  # fmt: skip
    print("| object | instrument | " + " | ".join(columns) + " |")
    print("|---|---|" + "---:|" * len(columns))
    rows: dict[str, list[dict[str, float]]] = {"old": [], "new": []}
    order = args.instruments.split(",")
    instruments = sorted(instruments, key=lambda item: order.index(item[0]))
    names = [path.name for path in find_banks(instruments[0][1])][args.start : args.start + args.objects]
    for bank_name in names:  # each object under every instrument in turn: they share the machine's load
        for name, folder, settings, samples in instruments:
            env = BankEnvironment(Path(folder) / bank_name)
            renderer = BlenderRenderer(dataclasses.replace(data.render, samples=samples))
            try:
                renderer.load(refs[env.name])
                row = measure(env, settings, renderer, samples)
            finally:
                renderer.close()
            rows[name].append(row)
            print(f"| {env.name} | {name} | " + " | ".join(f"{row[c]:.2f}" for c in columns) + " |", flush=True)
    print()
    means = {
        name: {c: float(np.mean([row[c] for row in found])) for c in columns} for name, found in rows.items() if found
    }
    for name, mean in means.items():
        print(f"| mean | {name} | " + " | ".join(f"{mean[c]:.2f}" for c in columns) + " |")
    if len(means) < 2:
        return
    old, new = means["old"], means["new"]
    noise = max(new["field_seeds"], new["render_seed"])
    print(f"\nbars (new): training poses {new['train']:.2f} dB (>= 35); all-eval - uniform "
          f"{new['all_eval_minus_uniform']:+.2f} dB (>= 3); noise {noise:.2f} against half the rotations' spread "
          f"{new['rotations'] / 2:.2f}; fit {new['fit_s'] / old['fit_s']:.2f}x the old one's wall time, "
          f"{new['fit_cpu_s'] / old['fit_cpu_s']:.2f}x its CPU time (<= 3)")  # fmt: skip


if __name__ == "__main__":
    main()
