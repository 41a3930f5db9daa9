"""Does the spread of a few views set their score? A controlled test on the validation objects.

    python -m data_gen bank --config configs/bank/quickstart_val_verdict.yaml
    python studies/spread_control/spread_control.py [--banks data/banks/quickstart-val-verdict] [--views 5]
        [--separations 0 40 60 80] [--antipodal 80] [--seeds 0 1] [--rows runs/spread_control/rows.jsonl]
        [--out studies/spread_control/figures/spread_control.png]

The verdict found that at 5 views the methods score in the reverse order of their spread
(``studies/verdict/view_spread.py``): ``random``'s clustered views beat the lattice's, with a field whose
surface is closer to the mesh. Between methods much else differs too. Here the spread is the one thing
that changes: per object and seed, every set starts from the same first view (the one every step-by-step
method starts from, ``rollout.candidate_set``'s first candidate) and draws its other views, step by step,
from the same candidates as the methods (``candidate_set`` at each step), uniformly at random among those
at least ``d`` degrees from every view so far (``sep d``; the farthest candidate when none is, counted
as a fallback). ``sep 0`` is a random draw like ``random``'s; a larger ``d`` spreads the set out, up to
about 90°, the most 5 directions can be apart. ``anti d`` (``--antipodal d``) is ``sep d`` with its second
view the candidate farthest from the first, near its antipode, as ``farthest``'s and ``uniform``'s second
views are (an antipodal view's silhouette is nearly the mirror of the first's, so it carves little that the
first did not). Beside them, the methods ``uniform``, ``farthest`` and ``random`` as the verdict runs
them (their first ``k`` of 20 views).

Each set is scored as the verdict's cells are (``configs/avs/quickstart_verdict.yaml``'s field and
scorer): the field fitted from scratch on the set, PSNR at the 40 evaluation views, ``acc`` (the field's
surface points to the mesh), ``vis``. Per set it prints the means of the spread (``nn``, ``overlap``,
``cov``: ``view_spread.spread``) and of the scores, each score also minus its object-seed's mean over the
sets, with a 95 % bootstrap interval over objects; then pairs (the least against the most separated set,
each ``anti d`` against ``sep d``, ``random`` against ``uniform`` and ``farthest``, ``uniform`` against
the most separated set: per object the mean over its seeds, the mean over objects with a bootstrap
interval, and wins); then Pearson r of PSNR with ``nn`` within object-seeds over the ``sep`` sets alone.
Rows are appended to ``--rows`` as they are scored, and a run resumes from them (the key: object, seed,
set). Tune nothing here on test or held-out objects: this runs on the validation split. Findings:
docs/avs.md, "The controlled test, on the validation objects".
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "verdict"))  # the verdict's spread measure
from view_spread import spread

from pun_lightning.app.evaluate import EvaluateConfig, scorer_for
from pun_lightning.avs.environment import BankEnvironment
from pun_lightning.avs.methods import SelectorParts
from pun_lightning.avs.rollout import NUM_VIEWS, candidate_set, select_and_score
from pun_lightning.avs.statistics import bootstrap_mean, object_difference
from pun_lightning.formats.banks import find_banks
from pun_lightning.geometry import angular_distance, load_eval_poses
from pun_lightning.metrics import ImageMetrics
from pun_lightning.plots import new_figure, save_figure
from pun_lightning.settings import from_mapping

METHODS = ("uniform", "farthest", "random")
SCORES = ("psnr", "ssim", "acc", "vis")


def separated_set(env: BankEnvironment, seed: int, views: int, separation_deg: float,
                  antipodal_second: bool = False) -> tuple[np.ndarray, int]:  # fmt: skip
    """(views, 3) directions: the shared first view, then at each step a random candidate of the methods'
    candidates at that step at least ``separation_deg`` from the views so far (the farthest when none is);
    and how many steps fell back to the farthest. ``antipodal_second``: the second view is the candidate
    farthest from the first (nearest its antipode), as ``farthest``'s and ``uniform``'s second views are;
    the later ones are drawn the same way."""
    rng = np.random.default_rng([seed, round(separation_deg * 10), 7919])
    chosen = [candidate_set(env, seed, 0)[0]]
    fallbacks = 0
    for step in range(1, views):
        candidates = candidate_set(env, seed, step)
        nearest = np.degrees(angular_distance(candidates, np.array(chosen)).min(axis=1))
        allowed = np.flatnonzero(nearest >= separation_deg)
        if antipodal_second and step == 1:
            chosen.append(candidates[int(np.argmax(nearest))])
        elif len(allowed):
            chosen.append(candidates[rng.choice(allowed)])
        else:
            fallbacks += 1
            chosen.append(candidates[int(np.argmax(nearest))])
    return np.array(chosen), fallbacks


def set_names(options) -> list[str]:
    """The sets scored: ``sep d`` per separation, ``anti d`` per antipodal separation, then the methods."""
    return ([f"sep {d:g}" for d in options.separations] + [f"anti {d:g}" for d in options.antipodal]
            + list(options.methods))  # fmt: skip


def score_sets(options, config: EvaluateConfig, done: dict[tuple, dict]) -> None:
    """Score every (object, seed, set) not in ``done``, appending each row to ``options.rows``."""
    eval_directions, metrics = load_eval_poses().c2w[:, :3, 3], ImageMetrics()
    sets = set_names(options)
    options.rows.parent.mkdir(parents=True, exist_ok=True)
    for seed in options.seeds:
        for bank in find_banks(options.banks):
            env = BankEnvironment(bank)
            if all((env.name, seed, name) in done for name in sets):
                continue
            scorer = scorer_for(config, env, metrics)
            for name in sets:
                if (env.name, seed, name) in done:
                    continue
                start = time.perf_counter()
                if name.startswith(("sep ", "anti ")):
                    kind, angle = name.split()
                    directions, fallbacks = separated_set(env, seed, options.views, float(angle), kind == "anti")
                    views = env.observe(directions)
                    scores = scorer.score(views, [options.views])[options.views]
                else:
                    selection = select_and_score(env, scorer, name, SelectorParts(), num_views=NUM_VIEWS, seed=seed,
                                                 score_at=[options.views])  # fmt: skip
                    views, scores, fallbacks = selection.views, selection.scores[options.views], 0
                    directions = views.c2w[: options.views, :3, 3]
                row = {"object": env.name, "seed": seed, "set": name, "views": options.views, "fallbacks": fallbacks,
                       **spread(directions[: options.views], eval_directions),
                       **{key: scores[key] for key in SCORES}, "seconds": time.perf_counter() - start}  # fmt: skip
                with options.rows.open("a") as handle:
                    handle.write(json.dumps(row) + "\n")
                done[(env.name, seed, name)] = row
                print(f"{env.name} seed {seed} {name:>9}: nn {row['nn']:5.1f}°  PSNR {row['psnr']:.2f}  "
                      f"acc {row['acc']:.3f}  ({row['seconds']:.0f} s)", flush=True)  # fmt: skip
            env.close()


def per_object_mean(values: np.ndarray, objects: np.ndarray) -> np.ndarray:
    """One value per object (in ``np.unique`` order): the mean of its object-seeds' ``values``."""
    return np.array([values[objects == name].mean() for name in np.unique(objects)])


def report(rows: list[dict], sets: list[str], out: str | None) -> None:
    by_key: dict[tuple, dict[str, dict]] = {}
    for row in rows:
        by_key.setdefault((row["object"], row["seed"]), {})[row["set"]] = row
    groups = [group for _, group in sorted(by_key.items()) if set(sets) <= set(group)]
    if not groups:
        print(f"no object-seed has a row of every set ({sets})")
        return
    objects = np.array([group[sets[0]]["object"] for group in groups])
    views = groups[0][sets[0]]["views"]
    print(f"# Spread against the score at {views} views, controlled (validation objects)\n")
    print(f"{len(groups)} object-seeds ({len(set(objects))} objects) with every set; Δ: minus the object-seed's "
          "mean over the sets, [95 % bootstrap over objects]\n")  # fmt: skip
    print("| set | nn (°) | overlap | cov (°) | fallbacks | acc | Δ acc | vis | PSNR | Δ PSNR |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    columns = {(name, key): np.array([group[name][key] for group in groups], dtype=float)
               for name in sets for key in ("nn", "overlap", "cov", "fallbacks", "acc", "vis", "psnr")}  # fmt: skip
    mean_psnr = np.mean([columns[name, "psnr"] for name in sets], axis=0)
    mean_acc = np.mean([columns[name, "acc"] for name in sets], axis=0)
    for name in sets:
        mean = {key: columns[name, key].mean() for key in ("nn", "overlap", "cov", "fallbacks", "acc", "vis", "psnr")}
        psnr_mean, low, high = bootstrap_mean(per_object_mean(columns[name, "psnr"] - mean_psnr, objects), 10_000)
        acc_mean, alow, ahigh = bootstrap_mean(per_object_mean(columns[name, "acc"] - mean_acc, objects), 10_000)
        print(f"| {name} | {mean['nn']:.1f} | {mean['overlap']:.2f} | {mean['cov']:.1f} | {mean['fallbacks']:.2f} | "
              f"{mean['acc']:.3f} | {acc_mean:+.3f} [{alow:+.3f}, {ahigh:+.3f}] | {mean['vis']:.3f} | "
              f"{mean['psnr']:.2f} | {psnr_mean:+.2f} [{low:+.2f}, {high:+.2f}] |")  # fmt: skip
    controlled = [name for name in sets if name.startswith("sep ")]
    pairs = [(controlled[0], controlled[-1])] if len(controlled) > 1 else []
    pairs += [(name, "sep " + name[5:]) for name in sets if name.startswith("anti ") and "sep " + name[5:] in sets]
    pairs += [(a, b) for a, b in (("random", "uniform"), ("random", "farthest")) if a in sets and b in sets]
    if controlled and "uniform" in sets:
        pairs.append(("uniform", controlled[-1]))
    if pairs:
        print("\nPairs (per object, mean over its seeds; mean over objects [95 % bootstrap], objects where the "
              "first is higher):\n")  # fmt: skip
    for a, b in pairs:
        psnr_of = {name: dict(zip(np.unique(objects), per_object_mean(columns[name, "psnr"], objects), strict=True))
                   for name in (a, b)}  # fmt: skip
        print(f"- {a} − {b}: {object_difference(psnr_of[a], psnr_of[b])} objects")
    if len(controlled) > 1:
        nn = np.array([[group[name]["nn"] for name in controlled] for group in groups])
        psnr = np.array([[group[name]["psnr"] for name in controlled] for group in groups])
        nn, psnr = nn - nn.mean(axis=1, keepdims=True), psnr - psnr.mean(axis=1, keepdims=True)
        rng = np.random.default_rng(0)
        draws = [np.corrcoef(nn[p].ravel(), psnr[p].ravel())[0, 1]
                 for p in (rng.integers(0, len(groups), len(groups)) for _ in range(5_000))]  # fmt: skip
        low, high = np.nanpercentile(draws, [2.5, 97.5])
        r = np.corrcoef(nn.ravel(), psnr.ravel())[0, 1]
        print(f"\nOver the controlled sets ({', '.join(controlled)}), within an object-seed: r(PSNR, nn) = {r:+.2f} "
              f"[{low:+.2f}, {high:+.2f}] (bootstrap over object-seeds)")  # fmt: skip
        raw = np.array([[group[name]["psnr"] for name in controlled] for group in groups])
        std, span = raw.std(axis=1, ddof=1).mean(), np.ptp(raw, axis=1).mean()
        print(f"How far apart sets of one object-seed score: the std of PSNR over the controlled sets, mean over "
              f"object-seeds, {std:.2f} dB; their range, {span:.2f} dB")  # fmt: skip
    if out:
        figure = new_figure(figsize=(4.8, 3.6), layout="constrained")
        axes = figure.add_subplot(1, 1, 1)
        greys = iter(np.linspace(0.75, 0.1, max(len(controlled), 1)))
        colours = {name: str(next(greys)) for name in controlled}  # the sep sets: darker, more separated
        colours.update({"uniform": "tab:blue", "farthest": "tab:green", "random": "tab:orange"})  # view_spread's
        colours.update({name: "tab:purple" for name in sets if name.startswith("anti ")})
        for index, name in enumerate(sets):
            nn = np.array([group[name]["nn"] for group in groups])
            d_psnr = np.array([group[name]["psnr"] for group in groups]) - mean_psnr
            marker = "o" if name.startswith("sep ") else "^" if name.startswith("anti ") else "s"
            axes.scatter(nn, d_psnr, s=10, alpha=0.35, color=colours.get(name, f"C{index}"), marker=marker)
            axes.errorbar(nn.mean(), d_psnr.mean(), fmt=marker, ms=7, color=colours.get(name, f"C{index}"),
                          mec="black", label=name)  # fmt: skip
        axes.axhline(0, color="grey", lw=0.5)
        axes.set_xlabel(f"mean nearest-neighbour angle of the {views} views (°)")
        axes.set_ylabel("PSNR − object-seed mean (dB)")
        axes.legend(fontsize=6, ncol=2)
        save_figure(figure, out)
        print(f"\nfigure: {out}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--banks", type=Path, default=Path("data/banks/quickstart-val-verdict"))
    parser.add_argument("--config", type=Path, default=Path("configs/avs/quickstart_verdict.yaml"),
                        help="the run whose field and scorer score the sets")  # fmt: skip
    parser.add_argument("--views", type=int, default=5)
    parser.add_argument("--separations", nargs="+", type=float, default=[0, 40, 60, 80])
    parser.add_argument("--antipodal", nargs="*", type=float, default=[],
                        help="separations of sets whose second view is the first's antipode (``anti d``)")  # fmt: skip
    parser.add_argument("--methods", nargs="*", default=list(METHODS))
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1])
    parser.add_argument("--rows", type=Path, default=Path("runs/spread_control/rows.jsonl"))
    parser.add_argument("--report_only", action="store_true", help="print the table from --rows, score nothing")
    parser.add_argument("--out", default=None, help="a figure: PSNR minus the object-seed's mean against nn")
    options = parser.parse_args()
    if not options.report_only and not find_banks(options.banks):
        raise SystemExit(
            f"{options.banks}: no view banks; python -m data_gen bank --config configs/bank/quickstart_val_verdict.yaml"
        )
    for key in ("separations", "antipodal"):
        if any(not 0 <= d < 180 for d in getattr(options, key)):
            raise SystemExit(f"--{key}: angles in degrees in [0, 180), got {getattr(options, key)}")
    raw = yaml.safe_load(options.config.read_text())
    config = from_mapping(EvaluateConfig, raw, "evaluate")
    lines = options.rows.read_text().splitlines() if options.rows.is_file() else []
    rows = [json.loads(line) for line in lines if line]
    done = {(row["object"], row["seed"], row["set"]): row for row in rows if row["views"] == options.views}
    if not options.report_only:
        score_sets(options, config, done)
    sets = set_names(options)
    report(list(done.values()), sets, options.out)


if __name__ == "__main__":
    main()
