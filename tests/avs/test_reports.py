"""The evaluate command's paired comparisons (wins.md), on hand-made scores."""

import numpy as np

from pun_lightning.avs.statistics import mean_std_over_seeds, paired_difference
from pun_lightning.avs.statistics import win_tie_loss as _win_tie_loss


def _pairs(differences: dict[str, list[float]], column: str = "psnr"):
    """(method row, reference row) pairs whose difference in ``column`` is given per object and seed."""
    return [({"object": name, column: 20.0 + d}, {"object": name, column: 20.0})
            for name, values in differences.items() for d in values]  # fmt: skip


def test_win_tie_loss_follows_the_metric_direction():
    pairs = _pairs({"a": [1.0, 0.0], "b": [-2.0]}, "psnr")
    assert _win_tie_loss(pairs, "psnr") == "1 / 1 / 1"
    pairs = [({"object": "a", "mse": 0.1}, {"object": "a", "mse": 0.2})]
    assert _win_tie_loss(pairs, "mse") == "1 / 0 / 0"  # lower MSE wins


def testpaired_difference_resamples_objects_not_seeds():
    # every object and seed 0.5 dB better: the interval is the point
    assert paired_difference(_pairs({"a": [0.5, 0.5], "b": [0.5]}), "psnr") == "+0.50 [+0.50, +0.50]"
    # one object +1, one −1 (each on three seeds): the mean is 0 and resampling the two objects spans ±1;
    # treating the six rows as independent would give a far narrower interval
    text = paired_difference(_pairs({"a": [1.0] * 3, "b": [-1.0] * 3}), "psnr")
    assert text == "+0.00 [-1.00, +1.00]"
    # later seeds on one object only: each object counts once, in the mean as in the interval (a mean over
    # the four pairs would be +0.50, weighing the object with three seeds three times)
    assert paired_difference(_pairs({"a": [1.0] * 3, "b": [-1.0]}), "psnr") == "+0.00 [-1.00, +1.00]"
    # Vis differences are printed with four decimals
    assert paired_difference(_pairs({"a": [0.001], "b": [0.003]}, "vis"), "vis").startswith("+0.0020 [+0.0010, ")


def test_the_table_mean_does_not_mix_object_sets_when_later_seeds_are_partial():
    def row(name, seed, psnr):
        return {"object": name, "seed": seed, "psnr": psnr}

    # seed 0 on three objects, seeds 1 and 2 only on the hard one: the mean is over the three objects
    # (each object's mean over its seeds), not the mean of the per-seed means ((20 + 12 + 14) / 3 ≈ 15.3)
    rows = [row("a", 0, 25.0), row("b", 0, 25.0), row("c", 0, 10.0), row("c", 1, 12.0), row("c", 2, 14.0)]
    mean, std = mean_std_over_seeds(rows, "psnr")
    assert mean == (25.0 + 25.0 + 12.0) / 3
    # the std over seeds is over the object that has every seed (c): std of 10, 12, 14
    assert abs(std - float(np.std([10.0, 12.0, 14.0]))) < 1e-12
    # a complete run: the same as the mean over seeds of the per-seed means, and their std
    rows = [row(name, seed, 20.0 + seed + (name == "b")) for name in "ab" for seed in (0, 1)]
    assert mean_std_over_seeds(rows, "psnr") == (21.0, 0.5)
    # one seed: std 0; no object with every seed: nan
    assert mean_std_over_seeds([row("a", 0, 20.0)], "psnr") == (20.0, 0.0)
    assert np.isnan(mean_std_over_seeds([row("a", 0, 20.0), row("b", 1, 22.0)], "psnr")[1])


def test_speed_ratios_compare_only_the_objects_both_methods_ran():
    from pun_lightning.app.reports import speed_ratios as _speed_ratios

    timing = {
        "pun": [{"object": "a", "seed": 0, "total_s": 1.0}, {"object": "b", "seed": 0, "total_s": 3.0}],
        "wd": [{"object": "a", "seed": 0, "total_s": 200.0}],  # capped to the first object
    }
    text = _speed_ratios(timing)
    assert "pun is 200× faster than wd (1.00 s against 200.0 s a selection, on the 1 object-seed pairs" in text


def test_the_verdict_tables_pair_objects_and_bound_the_headroom():
    from pun_lightning.app.reports import verdict_md

    rows = []
    for index, name in enumerate(("a/0", "b/0")):
        for k in (5, 10, 20):
            for seed in (0, 1, 2):
                rows.append({"object": name, "method": "pun", "seed": seed, "views": k, "psnr": 20.0 + k / 10 + seed})
                rows.append({"object": name, "method": "uniform", "seed": seed, "views": k, "psnr": 20.0 + index})
                rows.append({"object": name, "method": "farthest", "seed": seed, "views": k, "psnr": 19.0})
            rows.append({"object": name, "method": "tammes-ref", "seed": 0, "views": k, "psnr": 18.0})
            rows.append({"object": name, "method": "tammes-ref@r2.732", "seed": 0, "views": k, "psnr": 21.0})
        for seed in range(8):
            rows.append({"object": name, "method": "uniform-rotation", "seed": seed, "views": 20, "psnr": 20.0 + seed})
        rows.append({"object": name, "method": "all-eval", "seed": 0, "views": 40, "psnr": 30.0})
    text = verdict_md(rows, order=["uniform", "pun"])
    lines = text.splitlines()
    assert lines[4].startswith("| uniform | 2 | 20.50 | 20.50 | 20.50 |")  # the config's order first
    assert lines[5].startswith("| pun | 2 | 21.50 | 22.00 | 23.00 |")  # seeds 0-2 averaged per object
    # pun − uniform at 20 views: 23 − 20 on one object, 23 − 21 on the other
    assert next(line for line in lines if line.startswith("| pun | uniform |")).endswith(
        "| +2.50 [+2.00, +3.00], 2 of 2 |"
    )
    assert next(line for line in lines if line.startswith("| pun | farthest |")).endswith(
        "| +4.00 [+4.00, +4.00], 2 of 2 |"
    )
    # uniform is the better of the two on the objects both ran
    better = "| pun | the better of uniform and farthest on the 2 objects both ran (uniform) |"
    assert next(line for line in lines if line.startswith(better)).endswith("| +2.50 [+2.00, +3.00], 2 of 2 |")
    # farthest on one more object, where it is far better: the better of the two is still chosen, and PUN
    # compared, on the objects both ran
    extra = [
        {"object": "c/0", "method": method, "seed": 0, "views": k, "psnr": psnr}
        for k in (5, 10, 20)
        for method, psnr in (("pun", 40.0), ("farthest", 39.0))
    ]
    lines = verdict_md(rows + extra).splitlines()
    assert next(line for line in lines if line.startswith(better)).endswith("| +2.50 [+2.00, +3.00], 2 of 2 |")
    assert next(line for line in lines if line.startswith("| pun | farthest |")).endswith("3 of 3 |")
    assert "| tammes-ref | -3.00 [-3.00, -3.00], 0 of 2 |" in text  # the radius effect, 2 − 2.732
    assert "8 rotations of the uniform lattice on 2 objects; the best is 3.50 dB above their mean" in text
    assert "all-eval minus the rotations' mean: +6.50 dB" in text
    # each method against the rotations per object: pun 23 against their mean 23.5 and best 27
    assert "| pun | -0.50 [-0.50, -0.50], 0 of 2 | -4.00 [-4.00, -4.00], 0 of 2 |" in text
    assert "| uniform | -3.00 [-3.50, -2.50], 0 of 2 | -6.50 [-7.00, -6.00], 0 of 2 |" in text
    assert "| the best rotation | +3.50 [+3.50, +3.50], 2 of 2 |  |" in text
    assert "| all-eval (40 views) | +6.50 [+6.50, +6.50], 2 of 2 | +3.00 [+3.00, +3.00], 2 of 2 |" in text
    # an object whose rotations are not all scored yet is left out of the bound, and named
    partial = [{"object": "c/0", "method": "uniform-rotation", "seed": s, "views": 20, "psnr": 20.0} for s in (0, 1)]
    text = verdict_md(rows + partial)
    assert "8 rotations of the uniform lattice on 2 objects; the best is 3.50 dB" in text
    assert "Left out, with fewer rotations so far: c/0." in text
