"""What every shipped config resolves to, as plain data: the fit configs' ``--print_config`` (with the
values their links derive), the evaluate configs' ``EvaluateConfig`` and the sweep configs' ``SweepConfig``.

``tests/test_configs.py`` compares it with ``tests/fixtures/resolved_configs.json``, written by
``python tests/resolved_configs.py`` when the configs were written out in full: a config rewritten to
state only what differs (an include, a link) must resolve to the same values.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import sys
from pathlib import Path
from typing import Any

import yaml

REPO = Path(__file__).resolve().parents[1]
SNAPSHOT = REPO / "tests" / "fixtures" / "resolved_configs.json"
#: The fit configs and overlays a user runs (README, docs/training.md).
FIT_CONFIGS = (
    ("configs/quickstart.yaml",),
    ("configs/upnet_paper.yaml",),
    *(("configs/quickstart.yaml", f"configs/debug/{overlay}.yaml") for overlay in ("cpu", "fast_dev_run", "overfit")),
)


def derived(config: dict[str, Any]) -> dict[str, Any]:
    """A printed fit config with the values its links give (``--print_config`` leaves link targets out):
    ``model.num_anchors`` from ``data.nside``, ``model.metric`` from ``data.metric``, ``data.backbone``
    from ``model.backbone``, and a ViT's ``img_size`` from ``data.image_size`` (``model.image_size``)."""
    model, data = config.setdefault("model", {}), config.setdefault("data", {})
    if data.get("nside") is not None:
        model["num_anchors"] = 12 * data["nside"] ** 2
    if data.get("image_size") is not None and str(model.get("backbone")).startswith("vit"):
        model["backbone_kwargs"] = {**(model.get("backbone_kwargs") or {}), "img_size": data["image_size"]}
    model["metric"] = data.get("metric")
    data["backbone"] = model.get("backbone")
    return config


def fit_config(paths: tuple[str, ...]) -> dict[str, Any]:
    from pun_lightning.app.train import main

    args = ["fit", *[part for path in paths for part in ("--config", path)], "--print_config"]
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed), contextlib.suppress(SystemExit):
        main(args)
    return derived(yaml.safe_load(printed.getvalue()))


def evaluate_config(path: Path) -> dict[str, Any]:
    from pun_lightning.app.avs_cli import _parser
    from pun_lightning.app.evaluate import EvaluateConfig
    from pun_lightning.avs.policy import PolicyConfig

    options = _parser().parse_args(["evaluate", "--config", str(path)]).evaluate.as_dict()
    options.pop("config", None)
    resolved = dataclasses.asdict(EvaluateConfig(**options))
    # the policy mapping holds what differs from PolicyConfig: resolved, it is the whole policy but the
    # metric (which is the UMaps' unless set)
    defaults = {key: value for key, value in dataclasses.asdict(PolicyConfig()).items() if key != "metric"}
    resolved["policy"] = {**defaults, **resolved["policy"]}
    return resolved


def derived_overrides(overrides: dict[str, Any]) -> dict[str, Any]:
    """A sweep cell's dotted overrides with the values the fit links give (``fit.model.num_anchors``)."""
    if "fit.data.nside" in overrides:
        return {**overrides, "fit.model.num_anchors": 12 * overrides["fit.data.nside"] ** 2}
    return dict(overrides)


def sweep_config(path: Path) -> dict[str, Any]:
    """A sweep's settings and its cells (each cell's overrides, links derived), in grid order."""
    from pun_lightning.app.sweep import load_sweep_config

    config = load_sweep_config(path)
    settings = {key: value for key, value in dataclasses.asdict(config).items() if key not in ("grid", "zip")}
    settings["fixed"] = derived_overrides(config.fixed)
    settings["reference"] = None if config.reference is None else derived_overrides(config.reference)
    settings["cells"] = [derived_overrides(cell) for cell in config.variants()]
    return settings


def sweep_configs() -> list[Path]:
    """The shipped sweep configs (``configs/sweeps/include/`` holds the blocks they include)."""
    return sorted(path for path in (REPO / "configs" / "sweeps").rglob("*.yaml") if "include" not in path.parts)


def resolved_configs() -> dict[str, Any]:
    """Every shipped fit, evaluate and sweep config, resolved (JSON-ready)."""
    resolved = {" + ".join(paths): fit_config(paths) for paths in FIT_CONFIGS}
    for path in sorted((REPO / "configs" / "avs").glob("*.yaml")):
        resolved[str(path.relative_to(REPO))] = evaluate_config(path)
    for path in sweep_configs():
        resolved[str(path.relative_to(REPO))] = sweep_config(path)
    return json.loads(json.dumps(resolved, default=list))


if __name__ == "__main__":
    SNAPSHOT.write_text(json.dumps(resolved_configs(), indent=1, sort_keys=True) + "\n")
    print(f"written: {SNAPSHOT}", file=sys.stderr)
