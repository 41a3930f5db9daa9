"""View banks rendered with real bpy at tiny size, shared by the active-view-selection tests."""

from __future__ import annotations

import json

import pytest
import yaml

TINY_DATA = {
    "out_dir": "unused",
    "objects": {"source": "procedural", "categories": ["mug", "table", "bottle", "lamp"], "instances_per_category": 4},
    "render": {"resolution_px": 64, "samples": 4},
    "splits": {"heldout_categories": [], "train_fraction": 0.4, "val_fraction": 0.1, "seed": 0},
    "input_views": [0, 17],
    "nsides": [2],
}


@pytest.fixture(scope="session")
def tiny_data_config(tmp_path_factory):
    path = tmp_path_factory.mktemp("avs-config") / "data.yaml"
    path.write_text(yaml.safe_dump(TINY_DATA))
    return path


@pytest.fixture(scope="session")
def tiny_banks(tiny_data_config, tmp_path_factory):
    """Two test-object banks: 96 Fibonacci views and the 40 evaluation views at 64 px."""
    from data_gen.bank import BankConfig, make_banks

    out = tmp_path_factory.mktemp("banks")
    config = BankConfig(str(out), str(tiny_data_config), "test", max_objects=2, num_views=96)
    index = make_banks(config, progress=False)
    assert len(index["banks"]) == 2 and not index["failures"]
    return out


@pytest.fixture(scope="session")
def tiny_checkpoint(tiny_banks, tiny_dataset, tmp_path_factory):
    """A tiny UPNet (32 px; bank images are resized by its transform) fitted two epochs on the numpy-written
    shards, with an AVSRollout on the banks (called after each epoch)."""
    from pun_lightning.app.train import main

    root = tmp_path_factory.mktemp("avs-fit")
    data = tiny_dataset
    callback = {"class_path": "callbacks.AVSRollout",
                "init_args": {"banks": str(tiny_banks), "every_n_epochs": 1, "objects": 1, "num_views": 5,
                              "score_at": [2, 5], "num_candidates": 32}}  # fmt: skip
    cli = main(["fit", "--config", "tests/conf/tiny_upnet.yaml", "--data.root", str(data),
                f"--trainer.default_root_dir={root}", "--trainer.max_epochs=2",
                "--trainer.enable_checkpointing=true", f"--trainer.callbacks={json.dumps([callback])}"])  # fmt: skip
    rollout_callback = next(c for c in cli.trainer.callbacks if type(c).__name__ == "AVSRollout")
    return cli.trainer.checkpoint_callback.last_model_path or cli.trainer.checkpoint_callback.best_model_path, \
        rollout_callback  # fmt: skip
