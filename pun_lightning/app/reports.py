"""The benchmark's reports: scores.csv, table.{csv,md}, wins.md, timing.md, the figure, and protocol.md.

Everything here is written from the rows and timings ``evaluate`` gathered in memory (``write_reports``
returns the texts it wrote, and ``write_protocol`` gathers the suites from those, never from files).
Which rows are references and which are compared is read from the method registry's traits
(``pun_lightning.avs.methods``): the fixed sets (``all-eval``) are the upper bound, the methods that
retrain a backbone are the slow baselines of the speed ratios.
"""

from __future__ import annotations

import csv
import importlib.resources
import io
import json
from pathlib import Path
from typing import Any

import numpy as np

from pun_lightning.avs.backbones import get_backbone
from pun_lightning.avs.methods import first_with, get_method, method_names
from pun_lightning.avs.scoring import COLUMN_NOTES, HIGHER_IS_BETTER, TABLE_COLUMNS
from pun_lightning.avs.statistics import (
    mean_std_over_seeds,
    object_difference,
    paired_difference,
    per_object,
    win_tie_loss,
)
from pun_lightning.formats.records import write_text_atomic
from pun_lightning.plots import new_figure, save_figure


def write_reports(out: Path, rows: list[dict[str, Any]], timing: dict[str, list[dict[str, float]]],
                  methods: list[str], seeds: list[int], backbone: str,
                  failures: list[dict[str, str]] | None = None,
                  pending: list[dict[str, Any]] | None = None) -> dict[str, Any]:  # fmt: skip
    """Write scores.csv, table.{csv,md}, wins.md, timing.md, metric_vs_views.png and, when objects could
    not be opened, failures.json (table.md names them); returns the table, rows and texts. ``pending``:
    the cells a ``scored_only`` run found unscored (table.md counts them per method)."""
    failures = failures or []
    pending = pending or []
    columns = [column for column in TABLE_COLUMNS if any(column in row for row in rows)]
    handle = io.StringIO(newline="")
    writer = csv.DictWriter(handle, ["object", "method", "seed", "views", *columns])
    writer.writeheader()
    writer.writerows({key: row.get(key) for key in writer.fieldnames} for row in rows)
    write_text_atomic(out / "scores.csv", handle.getvalue())

    def final(method: str) -> list[dict[str, Any]]:
        chosen = [row for row in rows if row["method"] == method]
        return [row for row in chosen if row["views"] == max(r["views"] for r in chosen)] if chosen else []

    table = {}
    for method in methods:
        picked = final(method)
        table[method] = {"views": picked[0]["views"] if picked else 0,
                         **{column: mean_std_over_seeds(picked, column) for column in columns}}  # fmt: skip
    objects = len({row["object"] for row in rows})
    arrow = {column: "↑" if HIGHER_IS_BETTER[column] else "↓" for column in columns}
    header = ["method", "views", *[f"{column} {arrow[column]}" for column in columns]]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    handle = io.StringIO(newline="")
    writer = csv.writer(handle)
    writer.writerow(["method", "views", *[f"{c}_{s}" for c in columns for s in ("mean", "std")]])
    for method, entry in table.items():
        writer.writerow([method, entry["views"], *[f"{v:.6g}" for c in columns for v in entry[c]]])
        cells = [f"{entry[c][0]:.4g} ± {entry[c][1]:.2g}" for c in columns]
        lines.append(f"| {method} | {entry['views']} | " + " | ".join(cells) + " |")
    write_text_atomic(out / "table.csv", handle.getvalue())
    note = (f"\n{objects} objects × {len(seeds)} seeds; the mean over objects of each object's mean over seeds "
            "± the std over seeds of the per-seed mean over the objects with every seed; "
            f"reconstruction: {get_backbone(backbone).note}.\n")  # fmt: skip
    counts = {method: len({row["object"] for row in rows if row["method"] == method}) for method in methods}
    fewer = {method: count for method, count in counts.items() if 0 < count < objects}
    if fewer:
        note += ("\nOn fewer objects (max_objects_per_method): "
                 + ", ".join(f"{method} on {count}" for method, count in fewer.items())
                 + "; their rows, and their differences in wins.md, are over those objects only.\n")  # fmt: skip
    note += "".join(f"\n- {column}: {COLUMN_NOTES[column]}" for column in columns if column in COLUMN_NOTES) + "\n"
    weights = {"lpips": "lpips_weights", "lpips_alex": "lpips_alex_weights"}
    missing = [name for name in weights if name not in columns]
    if missing:
        note += f"\n{', '.join(missing)} left out: no local weights ({', '.join(weights[n] for n in missing)}).\n"
    if failures:
        names = ", ".join(failure["object"] + (f" ({failure['method']}, seed {failure['seed']})"
                                               if "method" in failure else "") for failure in failures)  # fmt: skip
        note += f"\n**{len(failures)} objects or cells failed and are not in the table**: {names} (failures.json).\n"
        write_text_atomic(out / "failures.json", json.dumps(failures, indent=2))
    pending_text = pending_counts(pending, cell_seconds(timing)) if pending else ""
    if pending:
        note += f"\n**{len(pending)} cells not scored yet** (scored_only): {pending_text}.\n"
    write_text_atomic(out / "table.md", "\n".join(lines) + "\n" + note)

    compared = ("psnr", "vis")
    header = " | ".join([*(f"{c} win / tie / loss" for c in compared), *(f"{c} Δ [95 % CI]" for c in compared)])
    wins = [f"| method | vs | {header} |", "|---|---|---|---|---|---|"]
    # the fixed sets (all-eval) are the upper bound: the same backbone on the 40 evaluation views
    for reference in (*method_names(wins_reference=True), *method_names(fixed_set=True)):
        base = {(r["object"], r["seed"]): r for r in final(reference)}
        for method in methods:
            if method == reference or get_method(method).fixed_set or not base:
                continue
            pairs = [(row, base[(row["object"], row["seed"])]) for row in final(method)
                     if (row["object"], row["seed"]) in base]  # fmt: skip
            if pairs:
                cells = [win_tie_loss(pairs, c) for c in compared] + [paired_difference(pairs, c) for c in compared]
                wins.append(f"| {method} | {reference} | " + " | ".join(cells) + " |")
    wins.append(
        "\nPer object and seed (same candidates and first view); a tie is an equal score (Vis saturates "
        "on simple objects). Δ: the method minus the reference, mean over objects and seeds, with a 95 % "
        "bootstrap interval that resamples objects (an interval containing 0: no difference shown)."
    )
    wins_md = "\n".join(wins) + "\n"
    write_text_atomic(out / "wins.md", wins_md)

    timing_lines = ["| method | select s | render s | inference s | retrain s | total s | score s | peak RAM MB"
                    " | peak GPU MB | fallbacks |", "|" + "---|" * 10]  # fmt: skip
    for method, entries in timing.items():

        def mean(key: str, entries=entries) -> float:
            return float(np.mean([entry.get(key, np.nan) for entry in entries]))

        timing_lines.append(
            f"| {method} | {mean('select_s'):.3f} | {mean('render_s'):.3f} | {mean('inference_s'):.3f} | "
            f"{mean('retrain_s'):.3f} | {mean('total_s'):.3f} | {mean('score_s'):.3f} | "
            f"{max(entry.get('peak_rss_mb', 0) for entry in entries):.0f} | "
            f"{mean('peak_gpu_mb') if any('peak_gpu_mb' in entry for entry in entries) else float('nan'):.0f} | "
            f"{sum(entry.get('fallbacks', 0) for entry in entries)} |"
        )
    ratios = speed_ratios(timing)
    write_text_atomic(
        out / "timing.md",
        "\n".join(timing_lines) + "\n\nSeconds per selection of one object "
        "(mean); peak RAM is the process's peak so far (methods run in one process). total s is the whole "
        "selection: candidates, rendering, inference and retraining.\n" + ratios,
    )
    plot_metric_vs_views(rows, methods, out / "metric_vs_views.png")
    summary = {"table": table, "objects": objects, "objects_per_method": counts, "seeds": list(seeds),
               "failures": failures, "pending": pending}  # fmt: skip
    write_text_atomic(out / "summary.json", json.dumps(summary, indent=2))
    return {"table": table, "rows": rows, "timing": dict(timing), "failures": failures, "objects": objects,
            "objects_per_method": counts, "wins_md": wins_md, "speed_md": ratios, "pending": pending,
            "pending_md": pending_text}  # fmt: skip


def cell_seconds(timing: dict[str, list[dict[str, float]]]) -> dict[str, float]:
    """Each method's mean seconds a finished cell took (selection and scoring)."""
    return {
        method: float(np.mean([e.get("total_s", 0.0) + e.get("score_s", 0.0) for e in entries]))
        for method, entries in timing.items()
        if entries
    }


def pending_counts(pending: list[dict[str, Any]], seconds: dict[str, float] | None = None) -> str:
    """The unscored cells per method, ``pun 3 (2 objects), wd 1 (1 object)``, in order of first appearance;
    with ``seconds`` (``cell_seconds``), what they would cost at the mean time of each method's finished
    cells (those of a method with none are counted apart)."""
    by_method: dict[str, list[dict[str, Any]]] = {}
    for cell in pending:
        by_method.setdefault(cell["method"], []).append(cell)
    parts = []
    for method, cells in by_method.items():
        objects = len({cell["object"] for cell in cells})
        parts.append(f"{method} {len(cells)} ({objects} object{'s' if objects != 1 else ''})")
    text = ", ".join(parts)
    if seconds is not None:
        known = sum(seconds[cell["method"]] for cell in pending if cell["method"] in seconds)
        unknown = sum(1 for cell in pending if cell["method"] not in seconds)
        apart = f", and {unknown} cells of methods with none finished" if unknown else ""
        text += f"; about {known / 3600:.1f} CPU-hours at the mean time of each method's finished cells here{apart}"
    return text


def paper_psnr() -> dict[str, dict[str, float]]:
    """The paper's PSNR at 20 views by suite and method (its Tab. 1), for protocol.md's "paper psnr"
    column: data shipped with the package (``pun_lightning/resources/paper/table1.json``)."""
    resource = importlib.resources.files("pun_lightning").joinpath("resources/paper/table1.json")
    return json.loads(resource.read_text())["psnr_at_20"]


def write_protocol(out: Path, results: dict[str, dict[str, Any]], backbone: str, seeds: list[int], num_views: int,
                   num_candidates: int) -> Path:  # fmt: skip
    """``protocol.md``: for each suite, the table at ``num_views`` with each method's object count and the
    paper's PSNR beside it, the paired differences (the suite's wins.md) and the speed ratios (timing.md)."""
    paper_scores = paper_psnr()
    lines = [f"# The protocol: {', '.join(results)}", "",
             f"Reconstruction: {get_backbone(backbone).note}. Seeds {list(seeds)}; "
             f"{num_views} views chosen from {num_candidates} candidates a step. Each suite's "
             "files (scores.csv, table.md, wins.md, timing.md, metric_vs_views.png, logs/) are in its folder.",
             ""]  # fmt: skip
    for name, result in results.items():
        paper = paper_scores.get(name, {})
        columns = [c for c in TABLE_COLUMNS if any(c in entry for entry in result["table"].values())]
        header = ["method", "views", "objects", *[f"{c} {'↑' if HIGHER_IS_BETTER[c] else '↓'}" for c in columns]]
        header.insert(4, "paper psnr")
        lines += [f"## {name}: {result['objects']} objects", "", "| " + " | ".join(header) + " |",
                  "|" + "---|" * len(header)]  # fmt: skip
        for method, entry in result["table"].items():
            cells = [f"{entry[c][0]:.4g} ± {entry[c][1]:.2g}" for c in columns]
            cells.insert(1, f"{paper[method]:.2f}" if method in paper else "–")
            count = result["objects_per_method"].get(method, 0)
            lines.append(f"| {method} | {entry['views']} | {count} | " + " | ".join(cells) + " |")
        lines += ["", "The mean is over objects of each object's mean over seeds; ± is the std over seeds of the "
                  "per-seed mean over the objects that have every seed (0 with one seed, nan when none has); "
                  "the paper's column is its 20-view PSNR (instant-NGP, ShapeNet objects at 512 px).", ""]  # fmt: skip
        lines += [verdict_md(result["rows"]), ""]
        lines += ["Paired differences (wins.md):", "", result["wins_md"].strip(), ""]
        if result["speed_md"]:
            lines += [result["speed_md"].strip(), ""]
        if result["failures"]:
            lines += [f"**{len(result['failures'])} objects or cells failed** (`{name}/failures.json`).", ""]
        if result.get("pending"):
            count, which = len(result["pending"]), result["pending_md"]
            lines += [f"**{count} cells not scored yet** (a `scored_only` report; resume scores them): {which}.", ""]
    path = out / "protocol.md"
    write_text_atomic(path, "\n".join(lines))
    return path


def reference_baselines(methods: list[str]) -> list[str]:
    """The methods of ``methods`` that are the reference's baselines, at their radius or moved."""
    return [m for m in methods if get_method(m).radius_m is not None or "@r" in m]


def in_order(present: list[str], order: list[str] | None) -> list[str]:
    """The methods of ``present`` in ``order`` (a config's), then the others in their own order."""
    return [m for m in (order or []) if m in present] + [m for m in present if m not in (order or [])]


def verdict_md(rows: list[dict[str, Any]], views: tuple[int, ...] = (5, 10, 20), order: list[str] | None = None) -> str:
    """The paper's Table 1 layout (every method, PSNR at each number of views, the reference's two PSNR
    conventions at the largest), PUN's paired differences with 95 % bootstrap intervals over objects
    (seeds averaged per object first), and the headroom of 8 rotations of the uniform lattice; methods
    in ``order`` (a config's), then any others in the order of the rows."""
    methods = in_order(list(dict.fromkeys(row["method"] for row in rows)), order)
    present = sorted({row["views"] for row in rows})
    views = tuple(k for k in views if k in present) or tuple(present[-1:])
    top = max(views)
    lines = [
        "Table 1 layout (mean over objects of the mean over seeds; all-eval at its 40 views):",
        "",
        "| method | objects | "
        + " | ".join(f"PSNR@{k}" for k in views)
        + f" | pooled@{top} | 32 poses@{top} | SSIM@{top} | Vis@{top} |",
        "|---|---:|" + "---:|" * (len(views) + 4),
    ]

    def mean_at(method: str, k: int, column: str = "psnr") -> float | None:
        values = per_object(rows, method, k, column)
        return float(np.mean(list(values.values()))) if values else None

    def cell(value: float | None, digits: int = 2) -> str:
        return "" if value is None else f"{value:.{digits}f}"

    for method in methods:
        last = max(r["views"] for r in rows if r["method"] == method) if get_method(method).fixed_set else top
        ks = [None] * (len(views) - 1) + [last] if get_method(method).fixed_set else list(views)
        cells = [cell(mean_at(method, k)) if k is not None else "" for k in ks]
        cells += [
            cell(mean_at(method, last, c), d)
            for c, d in (("psnr_pooled", 2), ("psnr_distinct", 2), ("ssim", 3), ("vis", 3))
        ]
        count = len(per_object(rows, method, last))
        lines.append(f"| {method} | {count} | " + " | ".join(cells) + " |")
    puns = [m for m in methods if get_method(m).takes_policy]
    if puns:
        better, both = better_coverage(rows, top)
        against = [m for m in methods if m in method_names(baseline=True)]
        against += reference_baselines(methods)
        lines += [
            "",
            "PSNR differences, method − baseline: mean over objects [95 % bootstrap interval over "
            "objects], wins of the objects both ran:",
            "",
            "| method | baseline | " + " | ".join(f"{k} views" for k in views) + " |",
            "|---|---|" + "---|" * len(views),
        ]
        for pun in puns:
            if better is not None:
                coverage = " and ".join(method_names(coverage=True))
                label = f"the better of {coverage} on the {len(both)} objects both ran ({better})"
                cells = [
                    object_difference(
                        per_object(rows, pun, k), {n: v for n, v in per_object(rows, better, k).items() if n in both}
                    )
                    for k in views
                ]
                lines.append(f"| {pun} | {label} | " + " | ".join(cells) + " |")
            for base in against:
                cells = [object_difference(per_object(rows, pun, k), per_object(rows, base, k)) for k in views]
                lines.append(f"| {pun} | {base} | " + " | ".join(cells) + " |")
        headline, lattice = (first_with(methods, headline=True), first_with(methods, lattice=True))
        pooled = [
            (c, object_difference(per_object(rows, headline, top, c), per_object(rows, lattice, top, c)))
            for c in ("psnr_pooled", "psnr_distinct")
            if headline is not None and lattice is not None
        ]
        if pooled:
            lines += [
                "",
                f"{headline} − {lattice} at {top} views in the reference's conventions: "
                + "; ".join(f"{c}: {d}" for c, d in pooled),
            ]
    moved = [(m, f"{m}@r2.732") for m in methods if get_method(m).radius_m is not None and f"{m}@r2.732" in methods]
    if moved:
        lines += [
            "",
            "The radius effect: the same directions observed at the reference's radius 2 minus at 2.732:",
            "",
            "| method | " + " | ".join(f"{k} views" for k in views) + " |",
            "|---|" + "---|" * len(views),
        ]
        for near, far in moved:
            cells = [object_difference(per_object(rows, near, k), per_object(rows, far, k)) for k in views]
            lines.append(f"| {near} | " + " | ".join(cells) + " |")
    by_object, short = rotations_by_object(rows, top)
    if by_object:
        full = len(next(iter(by_object.values())))
        spans = [max(v) - np.mean(v) for v in by_object.values()]
        stds = [np.std(v) for v in by_object.values()]
        lines += [
            "",
            f"Headroom at {top} views: {full} rotations of the uniform lattice on {len(by_object)} "
            f"objects; the best is {np.mean(spans):.2f} dB above their mean (std over rotations "
            f"{np.mean(stds):.2f} dB).",
        ]
        if short:
            lines[-1] += f" Left out, with fewer rotations so far: {', '.join(short)}."
        bound = next((m for m in methods if get_method(m).fixed_set), None)
        upper = per_object(rows, bound, fixed_set_views(rows, bound) or 40) if bound is not None else {}
        if upper:
            gaps = [upper[name] - np.mean(v) for name, v in by_object.items() if name in upper]
            lines[-1] += f" {bound} minus the rotations' mean: {np.mean(gaps):+.2f} dB."
        lines += ["", *headroom_table(rows, by_object, top, methods)]
    return "\n".join(lines)


def better_coverage(rows: list[dict[str, Any]], views: int) -> tuple[str | None, list[str]]:
    """Which coverage baseline (``uniform``, ``farthest``: the registry's ``coverage`` trait) scores higher
    at ``views`` on the objects all of them ran, and those objects (None and [] when they share none): a
    mean over other object sets would pick the one that ran on the easier objects."""
    scores = {m: per_object(rows, m, views) for m in method_names(coverage=True)}
    both = sorted(set.intersection(*(set(values) for values in scores.values())))
    if not both:
        return None, []
    return max(scores, key=lambda m: np.mean([scores[m][name] for name in both])), both


def rotations_by_object(rows: list[dict[str, Any]], views: int) -> tuple[dict[str, list[float]], list[str]]:
    """Each object's PSNRs of the rotations of the lattice (``uniform-rotation``) at ``views``, for the
    objects with the most rotations, and the names of those with fewer: the best of 3 of 8 (an object a
    run has not finished) is not the same bound."""
    rotations = method_names(rotation=True)
    by_object: dict[str, list[float]] = {}
    for row in rows:
        if row["method"] in rotations and row["views"] == views:
            by_object.setdefault(row["object"], []).append(float(row["psnr"]))
    full = max((len(v) for v in by_object.values()), default=0)
    short = sorted(name for name, v in by_object.items() if len(v) < full)
    return {name: v for name, v in by_object.items() if len(v) == full}, short


def fixed_set_views(rows: list[dict[str, Any]], method: str) -> int | None:
    """The number of views a fixed set (``all-eval``: the 40 evaluation views) was scored at, if it ran."""
    return max((r["views"] for r in rows if r["method"] == method), default=None)


def headroom_table(
    rows: list[dict[str, Any]], by_object: dict[str, list[float]], top: int, methods: list[str]
) -> list[str]:
    """Where each method's ``top``-view PSNR falls against the rotations of the uniform lattice, per object:
    minus their mean and minus their best (mean over objects [95 % bootstrap interval], wins); all-eval
    at its 40 views. A selection above the best of the rotations on most objects is more than a lucky
    placement of uniform-like views."""
    mean = {name: float(np.mean(v)) for name, v in by_object.items()}
    best = {name: float(np.max(v)) for name, v in by_object.items()}
    compared = [("the best rotation", best)]
    compared += [
        (m, per_object(rows, m, top)) for m in methods if not (get_method(m).rotation or get_method(m).fixed_set)
    ]
    compared += [
        (f"{m} ({fixed_set_views(rows, m)} views)", per_object(rows, m, fixed_set_views(rows, m)))
        for m in methods
        if get_method(m).fixed_set and fixed_set_views(rows, m) is not None
    ]
    lines = [
        f"PSNR at {top} views against the rotations of the lattice, per object (objects with rotations):",
        "",
        "| method | − the rotations' mean | − the best rotation |",
        "|---|---|---|",
    ]
    for name, values in compared:
        if set(values) & set(mean):
            against_best = "" if values is best else object_difference(values, best)
            lines.append(f"| {name} | {object_difference(values, mean)} | {against_best} |")
    return lines


def speed_ratios(timing: dict[str, list[dict[str, float]]]) -> str:
    """How many times faster each PUN variant selects than each retraining baseline (the ratio of mean
    ``total_s``) on the objects and seeds both ran, for timing.md: a baseline capped to fewer objects
    (``max_objects_per_method``) is compared on those objects only."""
    lines = []
    for baseline in method_names(needs="backbone"):
        if baseline not in timing:
            continue
        slow_by = {(entry.get("object"), entry.get("seed")): entry["total_s"] for entry in timing[baseline]}
        for method, entries in timing.items():
            if get_method(method).needs != "model":
                continue
            pairs = [(entry["total_s"], slow_by[key]) for entry in entries
                     if (key := (entry.get("object"), entry.get("seed"))) in slow_by]  # fmt: skip
            if not pairs:
                continue
            fast, slow = (float(np.mean(values)) for values in zip(*pairs, strict=True))
            lines.append(f"- {method} is {slow / fast:.0f}× faster than {baseline} ({fast:.2f} s against "
                         f"{slow:.1f} s a selection, on the {len(pairs)} object-seed pairs both ran)")  # fmt: skip
    return (
        "\nSpeed (the paper reports about 400× against its NeRF baselines):\n\n" + "\n".join(lines) + "\n"
        if lines
        else ""
    )


def plot_metric_vs_views(rows: list[dict[str, Any]], methods: list[str], path: Path,
                         metrics: tuple[str, ...] = ("psnr", "vis")) -> Path:  # fmt: skip
    """Mean metric against the number of views, one line per method (``all-eval`` as a dashed level)."""
    figure = new_figure(figsize=(5 * len(metrics), 3.6))
    axes = figure.subplots(1, len(metrics))
    for axis, metric in zip(np.atleast_1d(axes), metrics, strict=True):
        for method in methods:
            chosen = [row for row in rows if row["method"] == method and metric in row]
            if not chosen:
                continue
            ks = sorted({row["views"] for row in chosen})
            means = [np.mean([row[metric] for row in chosen if row["views"] == k]) for k in ks]
            if get_method(method).fixed_set:
                axis.axhline(means[-1], linestyle="--", color="grey", label=f"{method} ({ks[-1]} views)")
            else:
                axis.plot(ks, means, marker="o", markersize=3, label=method)
        axis.set_xlabel("number of views")
        axis.set_ylabel(metric)
        axis.grid(alpha=0.3)
    np.atleast_1d(axes)[0].legend(fontsize=7)
    figure.tight_layout()
    return save_figure(figure, path, dpi=120)
