"""``sweep table``: one table of a sweep's finished cells, in the paper's layout, and its figure.

Rows are variants (a cell's overrides without its seed keys) × evaluate methods; columns the metrics
at ``num_views`` (``all-eval`` at its 40 views) as mean ± std over repetitions (training seeds ×
selection seeds: the mean over objects of each repetition, then mean ± std of those means), and the
difference from the reference row in PSNR and Vis with a 95 % bootstrap interval over objects, paired
on the same object, selection seed and training seed. A sweep without an evaluate config tabulates
its models' ``test`` metrics instead. Written: ``table.csv``, ``table.md``, ``table.png``.
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Any

import numpy as np

from pun_lightning.app.sweep.config import SweepConfig, variant_of
from pun_lightning.app.sweep.runner import Cell, Plan, plan
from pun_lightning.app.sweep.stages import CELL_DONE, MODEL_DONE, read_record
from pun_lightning.avs.methods import get_method
from pun_lightning.avs.scoring import HIGHER_IS_BETTER, TABLE_COLUMNS
from pun_lightning.avs.statistics import mean_std_over_seeds, paired_difference
from pun_lightning.formats.records import write_text_atomic
from pun_lightning.plots import new_figure, save_figure

COMPARED = ("psnr", "vis")


def _label(variant: dict[str, Any], method: str | None) -> str:
    """``pun · policy.threshold=0.1``: the method, then each swept key without its stage."""
    parts = [f"{key.partition('.')[2]}={json.dumps(value)}" for key, value in variant.items()]
    return " · ".join(([method] if method else []) + parts) or "(base)"


def _final_rows(record: dict[str, Any]) -> list[dict[str, Any]]:
    """The rows at each method's largest number of views (``num_views``; ``all-eval``'s 40)."""
    largest: dict[tuple, int] = {}
    for row in record["rows"]:
        key = (row.get("suite"), row["method"])
        largest[key] = max(largest.get(key, 0), row["views"])
    return [row for row in record["rows"] if row["views"] == largest[(row.get("suite"), row["method"])]]


def failed_jobs(work: Plan, kinds=("cells", "models", "data")) -> list[tuple[Cell, str, dict[str, Any]]]:
    """The unfinished cells whose own job, model or dataset failed in its latest run (``error.json``),
    each with the kind of job that failed and its record (one entry per cell, the nearest failure)."""
    failed = []
    for cell in work.cells:
        jobs = [("cells", cell.name), ("models", cell.model), ("data", cell.data)]
        jobs = [(kind, name) for kind, name in jobs if kind in kinds and name is not None]
        if not jobs or work.done(*jobs[0]):
            continue
        for kind, name in jobs:
            record = work.error(kind, name)
            if record is not None:
                failed.append((cell, kind, record))
                break
    return failed


def _failure_lines(work: Plan, failed: list[tuple[Cell, str, dict[str, Any]]], seed_keys) -> list[str]:
    """The "Failed" section: each failed cell's variant, repeat, failed job and the error's last line."""
    if not failed:
        return []
    lines = ["", "## Failed", "", "| variant | repeat | failed job | reason | record |", "|---|---|---|---|---|"]
    for cell, kind, record in failed:
        variant = _label(variant_of(cell.overrides, seed_keys), None)
        repeat = json.dumps({key: cell.overrides[key] for key in seed_keys if key in cell.overrides}, sort_keys=True)
        reason = (record.get("reason") or "").strip().splitlines() or ["(no message)"]
        reason = reason[-1].replace("|", "\\|")
        reason = reason if len(reason) <= 300 else reason[:297] + "..."
        where = work.error_path(kind, record["name"]).relative_to(work.out)
        lines.append(f"| {variant} | {repeat} | {kind[:-1] if kind != 'data' else 'dataset'} {record['name']} | "
                     f"{reason} | {where} |")  # fmt: skip
    return [*lines, "", "A rerun (`sweep run`) runs the failed jobs again; the whole error is in failures.json."]


def collect(config: SweepConfig) -> tuple[list[dict[str, Any]], int, int]:
    """Every finished cell's final rows, each with ``variant`` (its label's overrides), ``repeat`` (its
    seed-key values) and ``seed`` (repeat and selection seed, the unit of mean ± std); and the
    numbers of finished and planned cells."""
    work = plan(config)
    rows, finished = [], 0
    names = [cell.name for cell in work.cells if cell.name is not None]
    for cell in work.cells:
        if cell.name is None:
            continue
        record = read_record(work.out / "cells" / cell.name / CELL_DONE)
        if record is None:
            continue
        finished += 1
        variant = variant_of(cell.overrides, config.seed_keys)
        repeat = {key: cell.overrides[key] for key in config.seed_keys if key in cell.overrides}
        for row in _final_rows(record):
            rows.append(
                {
                    **row,
                    "variant": variant,
                    "repeat": json.dumps(repeat, sort_keys=True),
                    "seed": f"{json.dumps(repeat, sort_keys=True)}/{row['seed']}",
                }
            )
    return rows, finished, len(names)


def write_table(config: SweepConfig) -> Path:
    """Write ``table.{csv,md,png}`` into the sweep's folder; returns ``table.md``."""
    out = Path(config.out_dir)
    if config.evaluate is None:
        return _write_model_table(config)
    rows, finished, planned = collect(config)
    work = plan(config)
    failed = failed_jobs(work)
    if not rows:
        failures = f"; {len(failed)} failed ({out}/failures.json)" if failed else ""
        raise FileNotFoundError(
            f"{out}: no finished cells yet{failures} (python -m pun_lightning sweep run --config ...)"
        )
    columns = [column for column in TABLE_COLUMNS if any(column in row for row in rows)]
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for row in rows:
        key = (row.get("suite") or "", json.dumps(row["variant"]), row["method"])
        groups.setdefault(key, []).append(row)
    reference_variant, reference_method = (
        config.reference_variant() if config.reference is not None else (json.loads(next(iter(groups))[1]), None)
    )
    suites = sorted({key[0] for key in groups})
    per_variant = reference_variant is None  # {method: X}: each variant against its own X
    if reference_method is None:  # the reference variant's first PUN method, else its first method
        methods = [key[2] for key in groups if key[1] == json.dumps(reference_variant)]
        reference_method = next((m for m in methods if get_method(m).headline), methods[0] if methods else None)
    reference_text = (
        f"{reference_method} of each variant" if per_variant else _label(reference_variant, reference_method)
    )
    arrow = {column: "↑" if HIGHER_IS_BETTER[column] else "↓" for column in columns}
    lines = [
        f"# Sweep {config.name}",
        "",
        f"{finished} of {planned} cells finished{f'; {len(failed)} failed (listed at the end)' if failed else ''}. "
        f"Reference: {reference_text}.",
        "",
    ]
    swept_seeds = [key for key in config.seed_keys if key in config.variants()[0]]
    csv_rows = []
    figure_rows = []
    for suite in suites:
        if suite:
            lines += [f"## {suite}", ""]
        header = [
            "variant",
            "views",
            *[f"{c} {arrow[c]}" for c in columns],
            *[f"{c} Δ ref [95 % CI]" for c in COMPARED],
        ]
        lines += ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        for (row_suite, variant_json, method), members in groups.items():
            if row_suite != suite:
                continue
            reference_json = variant_json if per_variant else json.dumps(reference_variant)
            reference_rows = groups.get((suite, reference_json, reference_method), [])
            by_pair = {(r["object"], r["seed"]): r for r in reference_rows}
            label = _label(json.loads(variant_json), method)
            stats = {column: mean_std_over_seeds(members, column) for column in columns}
            pairs = [(r, by_pair[(r["object"], r["seed"])]) for r in members if (r["object"], r["seed"]) in by_pair]
            same = members is reference_rows
            deltas = ["reference" if same else (paired_difference(pairs, c) if pairs else "n/a") for c in COMPARED]
            views = members[0]["views"]
            cells = [f"{stats[c][0]:.4g} ± {stats[c][1]:.2g}" for c in columns]
            lines.append(f"| {label} | {views} | " + " | ".join(cells) + " | " + " | ".join(deltas) + " |")
            csv_rows.append(
                {
                    "suite": suite,
                    "variant": label,
                    "method": method,
                    "views": views,
                    "objects": len({r["object"] for r in members}),
                    "repeats": len({r["seed"] for r in members}),
                    **{f"{c}_{s}": f"{v:.6g}" for c in columns for s, v in zip(("mean", "std"), stats[c], strict=True)},
                    **{f"{c}_delta": d for c, d in zip(COMPARED, deltas, strict=True)},
                }
            )
            figure_rows.append((f"{suite + ': ' if suite else ''}{label}", *stats["psnr"], same))
        lines.append("")
    lines += [
        f"Mean ± std over repetitions ({' × '.join([*swept_seeds, 'selection seeds'])}) of the mean over "
        "objects. Δ ref: this row minus the reference, paired on object, selection seed and training "
        "seed, with a 95 % bootstrap interval that resamples objects (an interval containing 0: no "
        "difference shown). Each cell's files: cells/<hash>/evaluate/.",
        *_failure_lines(work, failed, config.seed_keys),
    ]
    _write_csv(out / "table.csv", csv_rows)
    write_text_atomic(out / "table.md", "\n".join(lines) + "\n")
    _plot(figure_rows, out / "table.png", f"{config.name}: PSNR at the final view count")
    if config.fit is not None and config.test_after_fit:  # the models' own test metrics beside the cells'
        _write_model_table(config, "models")
    return out / "table.md"


def _write_model_table(config: SweepConfig, stem: str = "table") -> Path:
    """Each variant's model ``test`` metrics, mean ± std over its seed keys, in ``<stem>.{md,csv,png}``
    (``table`` for a training-only sweep, ``models`` beside a sweep's evaluate table)."""
    out = Path(config.out_dir)
    work = plan(config)
    groups: dict[str, list[dict[str, float]]] = {}
    seen: set[str] = set()  # cells that differ only in evaluate keys share a model: count it once
    for cell in work.cells:
        record = None if cell.model in seen else read_record(work.out / "models" / cell.model / MODEL_DONE)
        if record is None:
            continue
        seen.add(cell.model)
        variant = variant_of(cell.overrides, config.seed_keys)
        variant = {key: value for key, value in variant.items() if not key.startswith("evaluate.")}
        groups.setdefault(json.dumps(variant), []).append(record.get("test", {}))
    if not groups:
        raise FileNotFoundError(f"{out}: no finished models yet (python -m pun_lightning sweep run --config ...)")
    keys = sorted({key for members in groups.values() for record in members for key in record})
    lines = [
        f"# Sweep {config.name}",
        "",
        "| variant | models | " + " | ".join(keys) + " |",
        "|" + "---|" * (len(keys) + 2),
    ]
    csv_rows, figure_rows = [], []
    pearson = next((key for key in keys if "pearson" in key), None)
    for variant_json, members in groups.items():
        label = _label(json.loads(variant_json), None)
        stats = {
            key: (
                float(np.mean([m[key] for m in members if key in m])),
                float(np.std([m[key] for m in members if key in m])),
            )
            for key in keys
        }
        lines.append(
            f"| {label} | {len(members)} | " + " | ".join(f"{m:.4g} ± {s:.2g}" for m, s in stats.values()) + " |"
        )
        csv_rows.append(
            {
                "variant": label,
                "models": len(members),
                **{f"{k}_{s}": f"{v:.6g}" for k, (m, d) in stats.items() for s, v in (("mean", m), ("std", d))},
            }
        )
        if pearson is not None:
            figure_rows.append((label, *stats[pearson], False))
    lines += [
        "",
        f"Mean ± std over {', '.join(config.seed_keys)} of each model's `test` metrics (models/<hash>/model.json).",
    ]
    failed = {cell.model: (cell, kind, record) for cell, kind, record in failed_jobs(work, ("models", "data"))
              if cell.model is not None}  # one line per model, not per cell  # fmt: skip
    lines += _failure_lines(work, list(failed.values()), config.seed_keys)
    _write_csv(out / f"{stem}.csv", csv_rows)
    write_text_atomic(out / f"{stem}.md", "\n".join(lines) + "\n")
    if figure_rows:
        _plot(figure_rows, out / f"{stem}.png", f"{config.name}: {pearson}")
    return out / f"{stem}.md"


def _plot(rows: list[tuple[str, float, float, bool]], path: Path, title: str) -> None:
    """Horizontal bars of each row's mean with its std; the reference in a second colour."""
    figure = new_figure(figsize=(7, 0.4 * len(rows) + 1.2))
    axes = figure.add_subplot()
    labels, means, stds, reference = zip(*rows, strict=True)
    axes.barh(range(len(rows)), means, xerr=stds, color=["tab:orange" if r else "tab:blue" for r in reference])
    axes.set_yticks(range(len(rows)), labels, fontsize=7)
    axes.invert_yaxis()
    finite = [m for m in means if np.isfinite(m)]
    if finite:
        axes.set_xlim(min(finite) - 1.5 * (max(stds) if max(stds) > 0 else 1.0) - 0.5, max(finite) + max(stds) + 0.5)
    axes.set_title(title, fontsize=9)
    figure.tight_layout()
    save_figure(figure, path)


def _write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    """``rows`` as a CSV file, written whole (``write_text_atomic``)."""
    handle = io.StringIO(newline="")
    writer = csv.DictWriter(handle, list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    write_text_atomic(path, handle.getvalue())
