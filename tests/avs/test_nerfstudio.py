"""The nerfstudio adapter (pun_lightning.avs.nerfstudio) against stand-in ``ns-train`` / ``ns-eval`` on PATH.

nerfstudio itself lives in its own environment (it pins timm 0.6.7) and cannot be installed beside
this project, so the stand-ins take its place: they parse the same command lines, read the dataset
the adapter writes (its split lists included), "train" the mean training colour, and score it at the
test split as ns-eval writes its JSON. What is tested is the adapter: the dataset, the command lines,
the JSON read back into the table, and the errors.
"""

from __future__ import annotations

import json
import os
import stat
import sys
import textwrap

import numpy as np
import pytest

from pun_lightning.avs.nerfstudio import NerfstudioBackbone, NerfstudioConfig, NerfstudioError, write_split_dataset

NS_TRAIN = """
import json, os, sys
from pathlib import Path
args = sys.argv[1:]
if os.environ.get("STANDIN_FAIL"):
    print("CUDA error: out of memory (stand-in)"); sys.exit(3)
method, rest = args[0], args[1:]
parser_at = rest.index("nerfstudio-data")
flags, parser_args = rest[:parser_at], rest[parser_at + 1:]
options = dict(zip(flags[::2], flags[1::2]))
data = Path(options["--data"])
meta = json.loads((data / "transforms.json").read_text())
import numpy as np
from PIL import Image
def on_white(path):
    rgba = np.asarray(Image.open(data / path), dtype=np.float64) / 255
    return rgba[..., :3] * rgba[..., 3:] + 1 - rgba[..., 3:]
mean = np.mean([on_white(path).reshape(-1, 3).mean(0) for path in meta["train_filenames"]], axis=0)
out = Path(options["--output-dir"]) / options["--experiment-name"] / method / options["--timestamp"]
out.mkdir(parents=True)
(out / "config.yml").write_text(json.dumps({"data": str(data), "method": method, "mean": mean.tolist(),
                                            "flags": options, "dataparser_args": parser_args}))
"""

NS_EVAL = """
import json, os, sys
from pathlib import Path
import numpy as np
from PIL import Image
options = dict(zip(sys.argv[1::2], sys.argv[2::2]))
config = json.loads(Path(options["--load-config"]).read_text())
data = Path(config["data"])
meta = json.loads((data / "transforms.json").read_text())
psnrs = []
for path in meta["test_filenames"]:
    rgba = np.asarray(Image.open(data / path), dtype=np.float64) / 255
    truth = rgba[..., :3] * rgba[..., 3:] + 1 - rgba[..., 3:]
    psnrs.append(-10 * np.log10(np.mean((truth - np.asarray(config["mean"])) ** 2)))
results = {"psnr": float(np.mean(psnrs)), "psnr_std": float(np.std(psnrs)), "ssim": 0.5, "lpips": 0.25,
           "num_rays_per_sec": 1000.0, "fps": 1.0}
if os.environ.get("STANDIN_EMPTY"):
    results = {}
Path(options["--output-path"]).write_text(json.dumps({"experiment_name": "pun", "method_name": config["method"],
                                                       "checkpoint": "none", "results": results}))
"""


@pytest.fixture
def stand_ins(tmp_path, monkeypatch):
    """``ns-train`` and ``ns-eval`` stand-ins, first on PATH."""
    folder = tmp_path / "nerfstudio-env" / "bin"
    folder.mkdir(parents=True)
    for name, body in (("ns-train", NS_TRAIN), ("ns-eval", NS_EVAL)):
        path = folder / name
        path.write_text(f"#!{sys.executable}\n" + textwrap.dedent(body))
        path.chmod(path.stat().st_mode | stat.S_IXUSR)
    monkeypatch.setenv("PATH", f"{folder}{os.pathsep}{os.environ['PATH']}")
    return folder


def _mean_colour_psnr(views, eval_views) -> float:
    mean = np.mean([image.reshape(-1, 3).mean(0) for image in _on_white_uint8(views)], axis=0)
    return float(np.mean([-10 * np.log10(np.mean((image - mean) ** 2)) for image in _on_white_uint8(eval_views)]))


def _on_white_uint8(views):
    from pun_lightning.views import to_uint8

    rgba = to_uint8(views.rgba).astype(np.float64) / 255  # what the PNGs hold
    return rgba[..., :3] * rgba[..., 3:] + 1 - rgba[..., 3:]


@pytest.mark.slow  # an evaluate run with two subprocess "trainings"
@pytest.mark.blender
def test_the_adapter_trains_and_reads_ns_eval_back_into_the_table(stand_ins, tiny_banks, tmp_path):
    from pun_lightning.app.avs_cli import main
    from pun_lightning.avs.environment import BankEnvironment
    from pun_lightning.formats.banks import find_banks

    out = tmp_path / "eval"
    workdir = tmp_path / "ns-runs"
    settings = {"workdir": str(workdir), "iterations_per_view": 7}
    assert main(["evaluate", "--banks", str(tiny_banks), "--methods", "[uniform]", "--seeds", "[0]",
                 "--num_views", "3", "--num_candidates", "8", "--score_at", "[2,3]", "--max_objects", "1",
                 "--coverage_px", "32", "--backbone", "nerfstudio", "--nerfstudio", json.dumps(settings),
                 "--out_dir", str(out)]) == 0  # fmt: skip
    runs = sorted(workdir.iterdir())
    assert [run.name[:7] for run in runs] == ["02views", "03views"]
    config = json.loads((runs[1] / "run" / "pun" / "instant-ngp-bounded" / "run" / "config.yml").read_text())
    assert config["flags"]["--max-num-iterations"] == "21"  # 7 a view × 3 views
    assert config["flags"]["--pipeline.model.background-color"] == "white"
    assert config["dataparser_args"] == ["--orientation-method", "none", "--center-method", "none",
                                         "--auto-scale-poses", "False"]  # fmt: skip
    meta = json.loads((runs[1] / "data" / "transforms.json").read_text())
    assert len(meta["train_filenames"]) == 3 and len(meta["test_filenames"]) == 40
    assert meta["val_filenames"] == meta["test_filenames"] and len(meta["frames"]) == 43
    assert all({"fl_x", "w", "transform_matrix"} <= set(frame) for frame in meta["frames"])

    # the table holds ns-eval's numbers: the stand-in's mean-colour PSNR, worked out here again
    env = BankEnvironment(find_banks(tiny_banks)[0])
    log = json.loads(next((out / "logs").iterdir()).read_text())
    chosen = env.observe(np.asarray([step["requested"] for step in log["steps"]]))
    rows = {int(row.split(",")[3]): row.split(",") for row in (out / "scores.csv").read_text().splitlines()[1:]}
    header = (out / "scores.csv").read_text().splitlines()[0].split(",")
    at3 = dict(zip(header, rows[3], strict=True))
    assert float(at3["psnr"]) == pytest.approx(_mean_colour_psnr(chosen, env.eval_views()), abs=1e-4)
    assert float(at3["lpips_alex"]) == 0.25 and float(at3["ssim"]) == 0.5
    assert not {"mse", "acc", "cr"} & set(header) and float(at3["vis"]) > 0  # no MSE or mesh from ns-eval
    assert "an external nerfstudio" in (out / "table.md").read_text()
    env.close()


@pytest.mark.slow  # evaluate runs whose commands fail
@pytest.mark.blender
def test_failing_commands_fail_their_cell_by_name_and_missing_ones_are_refused(stand_ins, tiny_banks, tmp_path,
                                                                               monkeypatch, capsys):  # fmt: skip
    from pun_lightning.app.avs_cli import main

    with pytest.raises(FileNotFoundError, match=r"nerfstudio.ns_eval: '/nowhere/ns-eval' is not an executable"):
        NerfstudioBackbone(NerfstudioConfig(ns_eval="/nowhere/ns-eval"))
    with pytest.raises(SystemExit):  # the typed nerfstudio settings refuse the key when the config is read
        main(["evaluate", "--banks", str(tiny_banks), "--methods", "[random]", "--backbone", "nerfstudio",
              "--nerfstudio", '{"iterations": 5}', "--out_dir", str(tmp_path / "bad")])  # fmt: skip
    assert "does not accept option 'nerfstudio.iterations'" in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()

    from pun_lightning.avs.environment import BankEnvironment
    from pun_lightning.formats.banks import find_banks
    from pun_lightning.geometry.samplers import fibonacci_sphere

    env = BankEnvironment(find_banks(tiny_banks)[0])
    monkeypatch.setenv("STANDIN_EMPTY", "1")
    with pytest.raises(NerfstudioError, match=r"eval.json: ns-eval's results have no psnr; keys: \[\]"):
        NerfstudioBackbone().fit(env.observe(fibonacci_sphere(2)), env.eval_views())
    env.close()
    monkeypatch.delenv("STANDIN_EMPTY")

    monkeypatch.setenv("STANDIN_FAIL", "1")
    out = tmp_path / "eval"
    status = main(["evaluate", "--banks", str(tiny_banks), "--methods", "[random]", "--seeds", "[0]",
                   "--num_views", "2", "--num_candidates", "8", "--score_at", "[2]", "--max_objects", "2",
                   "--coverage_px", "32", "--backbone", "nerfstudio", "--out_dir", str(out)])  # fmt: skip
    assert status == 1
    failed = json.loads((out / "failures.json").read_text())
    assert len(failed) == 2  # both objects tried: the run went on after the first failure
    assert all("ns-train exited with status 3" in entry["reason"] and "out of memory" in entry["reason"]
               for entry in failed)  # fmt: skip


def test_the_split_dataset_lists_train_and_test_frames(tmp_path):
    from pun_lightning.geometry import intrinsics, look_at_directions
    from pun_lightning.geometry.samplers import fibonacci_sphere
    from pun_lightning.views import Views

    def views(count, size):
        c2w = look_at_directions(fibonacci_sphere(count), 2.732)
        rgba = np.random.default_rng(count).random((count, size, size, 4), dtype=np.float32)
        return Views(c2w, rgba, np.ones((count, size, size), np.float32), intrinsics(30.0, size))

    path = write_split_dataset(tmp_path / "data", views(2, 16), views(5, 32))
    meta = json.loads(path.read_text())
    assert meta["train_filenames"] == ["images/0000.png", "images/0001.png"]
    assert meta["test_filenames"][0] == "eval/images/0000.png" and len(meta["test_filenames"]) == 5
    sizes = [(frame["w"], frame["fl_x"]) for frame in meta["frames"]]
    assert sizes[0][0] == 16 and sizes[-1][0] == 32 and sizes[-1][1] == pytest.approx(2 * sizes[0][1])
    assert all((tmp_path / "data" / frame["file_path"]).is_file() for frame in meta["frames"])
