"""View banks rendered with real bpy at tiny size, shared by the active-view-selection tests."""

from __future__ import annotations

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
