"""One cell as one task: what a worker process (or this one) does to score an object, method and seed.

``score_cell(task)`` is the function the executors run (``pun_lightning.app.sweep.executors``: in this
process, on local worker processes, or as a Slurm array task through submitit). A task names its
cell completely (the suite's config, the object's bank or mesh, the method, the seed, the settings
the record must carry, the paths of the record and the selection log), so any process can run it.

What cells share is made once per process, not once per cell: the selection's parts (the UPNet
model; one per config), and the open environment and scorer of the last object (its views, its mesh,
its evaluation views, its coverage rays); a worker given the cells of one object in a row opens it
once. A claim (``cells/<name>.claim``, created exclusively) keeps a cell that one task is scoring from
being started by another, in this run or in another run on the same folder; ``cells.claim`` says
when a claim left by a killed task is taken over.
"""

from __future__ import annotations

import functools
import json
from pathlib import Path
from typing import Any

from data_gen.settings import RenderSettings
from pun_lightning.app.blender_environment import BlenderEnvironment, RenderedBankEnvironment
from pun_lightning.app.evaluate.cells import cell_record, claim, read_cell, release
from pun_lightning.app.evaluate.config import EvaluateConfig
from pun_lightning.app.parts import selection_parts
from pun_lightning.avs.backbones import get_backbone, make_backbone
from pun_lightning.avs.environment import BankEnvironment
from pun_lightning.avs.nerfstudio import NerfstudioError
from pun_lightning.avs.radiance_field import RadianceFieldError
from pun_lightning.avs.rollout import SelectionLog, select_and_score
from pun_lightning.avs.scoring import Scorer
from pun_lightning.formats.records import write_json_atomic
from pun_lightning.metrics import ImageMetrics

#: What ``score_cell`` returns: the cell was scored here, another task holds its claim, or its fit failed.
SCORED, CLAIMED, FAILED = "scored", "claimed", "failed"


def score_cell(task: dict[str, Any]) -> str | tuple[str, str]:
    """Score one cell and write its record (``cells.cell_record``) and selection log: ``SCORED``;
    ``CLAIMED`` when another task is scoring it or has scored it since the run was planned;
    ``(FAILED, reason)`` when its fit fails (``RadianceFieldError``, ``NerfstudioError``: the cell has
    no score, the others go on). Anything else raises (bad input, a bug): the run reports it after the
    cells that can finish."""
    config: EvaluateConfig = task["config"]
    cell = Path(task["cell"])
    if not claim(cell, config.claim_timeout_min):
        return CLAIMED
    try:
        if (
            config.resume
            and read_cell(cell, task["settings"], task["method"], task["object"], task["seed"]) is not None
        ):
            return CLAIMED  # another run finished it after this one planned: it is not scored again
        env, scorer = _object(config, task["path"], task["object_scale"])
        parts = parts_for(config).at_scale(env.object_scale)  # the scale sizes the retrained field's box
        logged = SelectionLog.load(Path(config.logs) / Path(task["log"]).name) if config.logs is not None else None
        try:
            run = select_and_score(env, scorer, task["method"], parts, config.num_views, task["seed"],
                                   config.num_candidates, task["settings"]["score_at"], log=logged,
                                   distinct=config.distinct_views)  # fmt: skip
        except (RadianceFieldError, NerfstudioError) as error:
            return FAILED, str(error)
        if logged is None:
            run.log.save(task["log"])
        write_json_atomic(cell, cell_record(task["method"], task["settings"], run, env.name, task["seed"]), indent=1)
        return SCORED
    finally:
        release(cell)


def open_object(config: EvaluateConfig, path: str | Path, object_scale: float):
    """The environment of one object: a view bank, or a mesh file rendered by Blender at ``object_scale``."""
    if config.banks is not None and config.candidates == "rendered":
        return RenderedBankEnvironment(Path(path), config.sampler)
    if config.banks is not None:
        return BankEnvironment(Path(path), config.sampler)
    return BlenderEnvironment(Path(path), RenderSettings(**config.render), sampler=config.sampler,
                              object_scale=object_scale)  # fmt: skip


def scorer_for(config: EvaluateConfig, env, image_metrics: ImageMetrics) -> Scorer:
    """The scorer of one object: its evaluation views and mesh, the config's backbone at its scale."""
    # the backbone's settings are the config key its entry names (radiance_field, nerfstudio), if any
    settings = getattr(config, get_backbone(config.backbone).key, None)
    backbone = make_backbone(config.backbone, settings, env.object_scale)
    holdout = None if config.holdout_views is None else env.holdout_views(config.holdout_views)
    return Scorer(env.eval_views(), *env.mesh(), backbone=backbone, metrics=image_metrics,
                  surface_samples=config.surface_samples, cr_threshold=config.cr_threshold,
                  coverage_px=config.coverage_px, holdout=holdout,
                  masked=config.holdout_views is not None)  # fmt: skip


#: This process's open object: (config key, path) → (environment, scorer); one at a time.
_OPEN: dict[tuple[str, str], tuple[Any, Scorer]] = {}


def _object(config: EvaluateConfig, path: str, object_scale: float) -> tuple[Any, Scorer]:
    key = (_key(config), str(path))
    if key not in _OPEN:
        close_objects()
        env = open_object(config, path, object_scale)
        _OPEN[key] = (env, scorer_for(config, env, _metrics(config.lpips_weights, config.lpips_alex_weights)))
    return _OPEN[key]


def close_objects() -> None:
    """Close this process's open object (the end of a run, or before the next object)."""
    for env, _ in _OPEN.values():
        env.close()
    _OPEN.clear()


def _key(config: EvaluateConfig) -> str:
    return json.dumps(config.cell_settings(config.methods[0]) | {"banks": config.banks}, sort_keys=True)


@functools.cache
def _metrics(lpips_weights: str | None, lpips_alex_weights: str | None) -> ImageMetrics:
    return ImageMetrics(lpips_weights, lpips_alex_weights)


_PARTS: dict[str, Any] = {}


def parts_for(config: EvaluateConfig, fresh: bool = False):
    """The selection's parts of ``config``, the model loaded once per process and config; ``fresh``
    loads them again (a run's start: the checkpoint file may have changed since)."""
    key = json.dumps([config.methods, config.ckpt, config.policy, config.oracle_nside, config.lpips_weights,
                      config.fuse_cpu, str(config.radiance_field), config.logs is not None], default=str)  # fmt: skip
    if fresh or key not in _PARTS:
        _PARTS.clear()  # one config's parts at a time
        _PARTS[key] = selection_parts([] if config.logs is not None else config.methods, config.ckpt,
                                      policy=config.policy, radiance_field=config.radiance_field,
                                      oracle_nside=config.oracle_nside, lpips_weights=config.lpips_weights,
                                      fuse_cpu=config.fuse_cpu)  # fmt: skip
    return _PARTS[key]
