"""Each ablation's paired difference from its default, next to the paper's (Tab. S3, PROTOCOL §4).

    python studies/ablations/ablations_vs_paper.py --sweeps runs/sweeps --out \\
        studies/ablations/figures/ablations_vs_paper.png

Reads ``<sweeps>/<name>/table.csv`` of the threshold, policy, metric and anchors sweeps (those that
have finished) and draws one panel per ablation: this project's Δ PSNR at 20 views with its 95 %
bootstrap interval over objects, and the paper's Δ (single numbers, no interval). Prints both.
"""

from __future__ import annotations

import argparse
import csv
import re
from pathlib import Path

from pun_lightning.plots import new_figure, save_figure

# (row label in the paper, the sweep's row label without "pun · ", the paper's PSNR); the first is the default.
PAPER = {
    "threshold": [
        ("τ 0.1", "policy.threshold=0.1", 36.0),
        ("τ 0.0", "policy.threshold=0.0", 35.3),
        ("τ 0.2", "policy.threshold=0.2", 35.7),
        ("τ 0.3", "policy.threshold=0.3", 35.8),
    ],
    "policy": [
        ("small+all", 'policy.filter="small" · policy.aggregation="all"', 37.4),
        ("disable+all", 'policy.filter="disable" · policy.aggregation="all"', 36.9),
        ("top-32+all", 'policy.filter="top-k" · policy.aggregation="all"', 36.8),
        ("single+all", 'policy.filter="single" · policy.aggregation="all"', 36.9),
        ("small+last", 'policy.filter="small" · policy.aggregation="last"', 36.9),
        ("small+diff", 'policy.filter="small" · policy.aggregation="diff"', 36.3),
        ("small+add", 'policy.filter="small" · policy.aggregation="add"', 35.7),
    ],
    "metric": [
        ("PSNR", 'data.metric="psnr"', 37.4),
        ("SSIM", 'data.metric="ssim"', 36.4),
        ("MSE", 'data.metric="mse"', 35.0),
        ("LPIPS", 'data.metric="lpips"', 36.1),
    ],
    "anchors": [
        ("48", "data.nside=2 · model.num_anchors=48", 36.0),
        ("12", "data.nside=1 · model.num_anchors=12", 35.4),
        ("108", "data.nside=3 · model.num_anchors=108", 36.1),
    ],
}
NUMBER = r"[+-−]?\d+\.\d+"


def _ours(path: Path) -> dict[str, tuple[float, float | None, float | None]]:
    """Row label (without the method) → (Δ, low, high); the reference row is (0, None, None)."""
    rows = {}
    for row in csv.DictReader(path.open()):
        label = row["variant"].split(" · ", 1)[1] if " · " in row["variant"] else row["variant"]
        if row["psnr_delta"] == "reference":
            rows[label] = (0.0, None, None)
            continue
        numbers = [float(x.replace("−", "-")) for x in re.findall(NUMBER, row["psnr_delta"])]
        if len(numbers) == 3:
            rows[label] = (numbers[0], numbers[1], numbers[2])
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sweeps", default="runs/sweeps")
    parser.add_argument("--out", default="studies/ablations/figures/ablations_vs_paper.png")
    options = parser.parse_args()
    panels = [(name, rows) for name, rows in PAPER.items() if (Path(options.sweeps) / name / "table.csv").is_file()]
    if not panels:
        raise SystemExit(f"{options.sweeps}: no finished threshold, policy, metric or anchors sweep (table.csv)")
    figure = new_figure(figsize=(3.4 * len(panels), 3.4))
    for column, (name, rows) in enumerate(panels):
        ours = _ours(Path(options.sweeps) / name / "table.csv")
        axes = figure.add_subplot(1, len(panels), column + 1)
        default = rows[0][2]
        print(f"{name}: row, paper Δ, this project's Δ [95 % CI]")
        for y, (paper_label, label, psnr) in enumerate(rows):
            axes.scatter([psnr - default], [y], marker="s", color="tab:grey", label="paper" if y == 0 else None)
            if label in ours:
                delta, low, high = ours[label]
                error = None if low is None else [[delta - low], [high - delta]]
                axes.errorbar([delta], [y + 0.15], xerr=error, fmt="o", color="tab:blue", capsize=2,
                              label="this project (95 % CI)" if y == 0 else None)  # fmt: skip
                interval = "" if low is None else f" [{low:+.2f}, {high:+.2f}]"
                print(f"  {paper_label}: {psnr - default:+.1f}, {delta:+.2f}{interval}")
            else:
                print(f"  {paper_label}: {psnr - default:+.1f}, not run")
        axes.axvline(0, color="black", lw=0.6)
        axes.set_yticks(range(len(rows)), [row[0] for row in rows], fontsize=8)
        axes.invert_yaxis()
        axes.set(xlabel="Δ PSNR@20 from the default (dB)", title=name)
        if column == 0:
            axes.legend(fontsize=7, loc="lower left")
    figure.tight_layout()
    save_figure(figure, options.out)
    print(f"wrote {options.out}")


if __name__ == "__main__":
    main()
