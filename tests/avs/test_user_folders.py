"""Every command that writes into a folder a user names leaves the user's files as they were.

A folder is filled with a user's own work (a nerfstudio capture whose ``images/`` is a symbolic link to
the photos, a ``table.md``, a ``summary.json``, notes), then each command that takes an output folder is
pointed at it, as a user would run it: each either refuses in one line or writes only its own files
beside them, and afterwards every file of the user's (the photos behind the link too) is byte for byte
what it was, and no file of the user's is gone (docs/reliability.md).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from pun_lightning.formats.banks import find_banks

FIXTURE = Path(__file__).resolve().parents[1] / "fixtures" / "num_official"


def _users_folder(root: Path) -> Path:
    """A user's folder: a nerfstudio capture (transforms.json, images/ linked to the photos elsewhere) and
    files named as the commands name their own outputs."""
    photos = root / "photos"
    photos.mkdir(parents=True)
    for index in range(2):
        (photos / f"frame_{index:04d}.png").write_bytes(f"photo {index}".encode())
    folder = root / "mine"
    folder.mkdir()
    (folder / "images").symlink_to(photos, target_is_directory=True)
    frames = [{"file_path": f"images/frame_{i:04d}.png", "transform_matrix": np.eye(4).tolist()} for i in range(2)]
    (folder / "transforms.json").write_text(json.dumps({"camera_angle_x": 0.6, "frames": frames}))
    for name, text in {"table.md": "my table", "summary.json": '{"mine": 1}', "notes.txt": "notes",
                       "banks.json": '{"mine": 1}', "sweep.yaml": "name: mine\n"}.items():  # fmt: skip
        (folder / name).write_text(text)
    (folder / "cells").mkdir()
    (folder / "cells" / "my_cell.json").write_text('{"mine": 1}')
    return folder


def _snapshot(root: Path) -> dict[str, bytes | str]:
    """Every file under ``root`` (through links) by its content, and every link by its target."""
    found: dict[str, bytes | str] = {}
    for path in sorted(root.rglob("*")):
        key = str(path.relative_to(root))
        if path.is_symlink():
            found[key] = f"-> {path.readlink()}"
        if path.is_file():
            found[key + ("" if not path.is_symlink() else " (target)")] = path.read_bytes()
    return found


def _run(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", *args], capture_output=True, text=True, timeout=600, cwd=cwd)


def _kept(before: dict[str, bytes | str], after: dict[str, bytes | str]) -> list[str]:
    """The user's entries that changed or are gone (new files of the command's own are not the user's)."""
    return sorted(key for key, value in before.items() if after.get(key) != value)


@pytest.mark.slow  # seven commands as processes: about 40 s
@pytest.mark.blender  # tiny_banks, and bank renders
def test_no_command_changes_or_removes_a_users_files(tiny_banks, tiny_data_config, tmp_path):
    folder = _users_folder(tmp_path)
    before = _snapshot(tmp_path)
    bank = str(find_banks(tiny_banks)[0])
    refused = {}

    def refuses(name: str, done: subprocess.CompletedProcess, fragment: str) -> None:
        lines = done.stderr.strip().splitlines()
        assert done.returncode != 0 and lines and fragment in lines[-1], (name, done.stderr[-2000:])
        refused[name] = lines[-1]

    # evaluate: a folder with files it did not write is refused, nothing written
    refuses("evaluate", _run("pun_lightning", "evaluate", "--banks", bank, "--methods", "[random]", "--seeds", "[0]",
                             "--num_views", "2", "--num_candidates", "8", "--score_at", "[2]", "--coverage_px",
                             "16", "--surface_samples", "100", "--out_dir", str(folder)), "did not write")  # fmt: skip
    # select --export: transforms.json is not an export of this project
    refuses("select --export", _run("pun_lightning", "select", "--object", bank, "--method", "random",
                                    "--num-views", "2", "--num-candidates", "8", "--score", "false", "--export",
                                    str(folder)), "nothing was removed or written")  # fmt: skip
    # sweep run: not a sweep's folder
    evaluate = tmp_path / "evaluate.yaml"
    evaluate.write_text(yaml.safe_dump({"banks": bank, "methods": ["random"], "seeds": [0], "num_views": 2,
                                        "num_candidates": 8, "score_at": [2], "coverage_px": 16,
                                        "surface_samples": 100}))  # fmt: skip
    sweep = tmp_path / "sweep.yaml"
    sweep.write_text(yaml.safe_dump({"name": "mine", "out_dir": str(folder), "evaluate": str(evaluate),
                                     "grid": {"evaluate.num_views": [2]}, "wandb": False}))  # fmt: skip
    refuses("sweep run", _run("pun_lightning", "sweep", "run", "--config", str(sweep)), "did not write")
    # next-view --out: onto the capture's own transforms.json is refused
    refuses("next-view --out", _run("pun_lightning", "next-view", "--method", "uniform", "--captures",
                                    str(folder), "--out", str(folder / "transforms.json")),
            "a file that next-view did not write")  # fmt: skip
    # import-num and bank write only their own files beside the user's, --overwrite removes only those
    for overwrite in ([], ["--overwrite", "true"]):
        done = _run("data_gen", "import-num", "--src", str(FIXTURE), "--out", str(folder), *overwrite)
        assert done.returncode == 0, done.stderr[-2000:]
    done = _run("data_gen", "bank", "--config", str(_bank_config(tmp_path, tiny_data_config, folder)))
    assert done.returncode == 1 and "banks.json" in done.stderr, done.stderr[-2000:]  # the user's banks.json
    assert _kept(before, _snapshot(tmp_path)) == [], refused


def _bank_config(root: Path, data_config: Path, out: Path) -> Path:
    path = root / "bank.yaml"
    path.write_text(yaml.safe_dump({"out_dir": str(out), "data_config": str(data_config), "split": "test",
                                    "max_objects": 1, "num_views": 8}))  # fmt: skip
    return path


def test_an_output_folder_is_made_its_commands_or_refused(tmp_path):
    """evaluate overwrote a user's table.md in its out_dir; a folder is the command's own (its marker), an
    earlier run's (its own names only, adopted), or refused naming the files, with nothing written."""
    from pun_lightning.app.evaluate.run import EVALUATE_OUTPUTS
    from pun_lightning.formats.records import OUTPUT_MARKER, FolderNotOwnedError, claim_output

    users = tmp_path / "users"
    users.mkdir()
    (users / "table.md").write_text("mine")
    with pytest.raises(FolderNotOwnedError, match=r"users: holds files that evaluate did not write \(table\.md\)"):
        claim_output(users, "evaluate", EVALUATE_OUTPUTS, earlier=False)
    assert sorted(path.name for path in users.iterdir()) == ["table.md"]
    earlier = tmp_path / "earlier"  # an evaluate folder from before the marker: its own names only
    (earlier / "cells").mkdir(parents=True)
    for name in ("table.md", "summary.json", "table.md.123.tmp", "summary.json.corrupt.1"):
        (earlier / name).write_text("x")
    claim_output(earlier, "evaluate", EVALUATE_OUTPUTS, earlier=True)
    assert json.loads((earlier / OUTPUT_MARKER).read_text())["producer"] == "evaluate"
    claim_output(earlier, "evaluate", EVALUATE_OUTPUTS, earlier=True)  # its own, again
    with pytest.raises(FolderNotOwnedError, match=r"an output folder of 'evaluate'.*not of sweep"):
        claim_output(earlier, "sweep", frozenset(), earlier=True)
    (earlier / "notes.txt").write_text("mine")  # a marked folder stays its command's
    claim_output(earlier, "evaluate", EVALUATE_OUTPUTS, earlier=True)
    mixed = tmp_path / "mixed"  # cells/ beside a user's file: not adopted
    (mixed / "cells").mkdir(parents=True)
    (mixed / "notes.txt").write_text("mine")
    with pytest.raises(FolderNotOwnedError, match=r"notes\.txt"):
        claim_output(mixed, "evaluate", EVALUATE_OUTPUTS, earlier=True)
    assert not (mixed / OUTPUT_MARKER).exists()
    fresh = tmp_path / "new" / "run"
    claim_output(fresh, "evaluate", EVALUATE_OUTPUTS, earlier=False)
    assert sorted(path.name for path in fresh.iterdir()) == [OUTPUT_MARKER]
