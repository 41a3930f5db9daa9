"""The studies' reports: the verdict's comparisons, read from its comparisons.yaml."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest
import yaml

STUDIES = Path(__file__).resolve().parents[1] / "studies"


@pytest.fixture(scope="module")
def report():
    spec = importlib.util.spec_from_file_location("verdict_report", STUDIES / "verdict" / "report.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


COMPARISONS = yaml.safe_load((STUDIES / "verdict" / "comparisons.yaml").read_text())
HEADLINE, SEED_PAIRS = COMPARISONS["headline"], COMPARISONS["seed_pairs"]


def test_the_headline_pairs_each_suite_and_both_together(report):
    def rows(offset: float) -> list[dict]:
        out = []
        for name in ("a/0", "b/0"):
            out.append({"object": name, "method": "pun", "seed": 0, "views": 20, "psnr": 21.0 + offset})
            out.append({"object": name, "method": "uniform", "seed": 0, "views": 20, "psnr": 20.0})
            out.append({"object": name, "method": "all-eval", "seed": 0, "views": 40, "psnr": 30.0})
            for seed in range(8):
                out.append(
                    {"object": name, "method": "uniform-rotation", "seed": seed, "views": 20, "psnr": 20.0 + seed}
                )
        return out

    text = report.headline_md(HEADLINE, {"num-inst": rows(0.0), "num-cat": rows(2.0)})
    lines = text.splitlines()
    assert lines[0] == "| comparison | views | num-inst | num-cat | both suites |"
    # the same object names in two suites stay two objects in "both suites"
    pun_uniform = "| `pun` − `uniform` | 20 | +1.00 [+1.00, +1.00], 2 of 2 | +3.00 [+3.00, +3.00], 2 of 2 | "
    assert pun_uniform + "+2.00 [+1.00, +3.00], 4 of 4 |" in lines
    best = "| the best of the rotations − the mean of the rotations | 20 | +3.50"
    assert any(line.startswith(best) for line in lines)
    assert any(line.startswith("| `all-eval` (40 views) − the mean of the rotations | 20 | +6.50") for line in lines)
    # rows that no suite can pair (farthest, the reference's baselines) are left out
    assert "farthest" not in text and "tammes-ref" not in text
    # the better of uniform and farthest, per suite: farthest where it is better on the objects both ran
    cat = [*rows(2.0), {"object": "a/0", "method": "farthest", "seed": 0, "views": 20, "psnr": 22.0}]
    line = next(line for line in report.headline_md(HEADLINE, {"num-cat": cat}).splitlines() if "the better of" in line)
    assert line == "| `pun` − the better of `uniform` and `farthest` | 20 | +1.00 [+1.00, +1.00], 1 of 1 |"
    # the reference's directions at its radius 2 and at 2.732: the radius effect, labelled by radius
    radius = [
        *rows(0.0),
        {"object": "a/0", "method": "tammes-ref", "seed": 0, "views": 20, "psnr": 18.0},
        {"object": "a/0", "method": "tammes-ref@r2.732", "seed": 0, "views": 20, "psnr": 19.5},
    ]
    lines = report.headline_md(HEADLINE, {"num-inst": radius}).splitlines()
    assert "| `pun` − `tammes-ref` at 2 | 20 | +3.00 [+3.00, +3.00], 1 of 1 |" in lines
    assert "| `pun` − `tammes-ref` at 2.732 | 20 | +1.50 [+1.50, +1.50], 1 of 1 |" in lines
    assert "| `tammes-ref` at 2.732 − `tammes-ref` at 2 | 20 | +1.50 [+1.50, +1.50], 1 of 1 |" in lines


def test_the_seeds_table_counts_seeds_and_pairs_each_seed_with_itself(report):
    def row(name: str, method: str, seed: int, psnr: float) -> dict:
        return {"object": name, "method": method, "seed": seed, "views": 20, "psnr": psnr}

    # pun: a/0 at seeds 0, 1 (20, 22), b/0 at seed 0 (25); uniform: a/0 at 0, 1 (21, 21), b/0 at 0 (24)
    inst = [row("a/0", "pun", 0, 20.0), row("a/0", "pun", 1, 22.0), row("b/0", "pun", 0, 25.0)]
    inst += [row("a/0", "uniform", 0, 21.0), row("a/0", "uniform", 1, 21.0), row("b/0", "uniform", 0, 24.0)]
    inst += [row("a/0", "uniform-rotation", seed, 20.0 + seed) for seed in range(8)]  # a rotation, not a seed
    inst += [{"object": "a/0", "method": "all-eval", "seed": 0, "views": 40, "psnr": 30.0}]
    lines = report.seeds_md(SEED_PAIRS, {"num-inst": inst}).splitlines()
    assert "| method | objects | with 1 / 2 seeds | std over seeds of an object's PSNR@20: mean (max) |" in lines
    spread = np.std([20.0, 22.0], ddof=1)
    assert f"| pun | 2 | 1 / 1 | {spread:.2f} ({spread:.2f}), 1 object |" in lines
    assert "| uniform | 2 | 1 / 1 | 0.00 (0.00), 1 object |" in lines
    assert not any(line.startswith(("| uniform-rotation", "| all-eval")) for line in lines)
    # seed 0: a/0 -1, b/0 +1; seed 1: a/0 +1 (b/0 has no seed 1); the mean over seeds: a/0 0, b/0 +1
    assert "| `pun` − `uniform` | 0 | +0.00 [-1.00, +1.00], 1 of 2 |" in lines
    assert "| `pun` − `uniform` | 1 | +1.00 [+1.00, +1.00], 1 of 1 |" in lines
    assert "| `pun` − `uniform` | mean over seeds | +0.50 [+0.00, +1.00], 1 of 2 |" in lines
    assert not any("farthest" in line for line in lines)  # a pair that nothing ran is left out
    # two suites: the same object names stay two objects in "both suites"
    text = report.seeds_md(SEED_PAIRS, {"num-inst": inst, "num-cat": inst})
    assert "| pun | 4 | 2 / 2 |" in text
    assert "| `pun` − `uniform` | 1 | +1.00 [+1.00, +1.00], 1 of 1 | +1.00 [+1.00, +1.00], 1 of 1 | +1.00" in text
