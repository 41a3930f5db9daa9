"""``AVSRollout``: periodic active-view-selection rollouts with the model being trained.

Every ``every_n_epochs`` validation epochs, on rank zero only, for the first ``objects`` view banks
under ``banks``: run every method of ``methods`` (PUN variants by name, e.g. ``pun``,
``pun:disable+all``, ``pun:small+all@0.2``, next to ``uniform`` and ``random``) from the same
seeded candidates and first view (``pun_lightning.avs.rollout``), score the first 5/10/20 views
(coverage and fused-point PSNR, ``pun_lightning.avs.scoring``) and log, averaged over the objects:

- ``avs/<method>/psnr@<k>``, ``avs/<method>/vis@<k>``;
- ``avs/<method>/psnr_gap_uniform@<k>`` (the method minus ``uniform``; when ``uniform`` runs);
- a figure of the chosen views per method (PNG under ``<log_dir>/avs/``, and to W&B).

Methods that do not read the model in training (``Method.cacheable`` in the registry,
``pun_lightning.avs.methods``: all but those that need ``model``) choose the same views on every
call, since the banks, candidates and seed are fixed; they are selected and scored on the first call
and reused after. Each selection is ``select_and_score``, the loop ``evaluate`` and ``select`` run; a
fixed set (``all-eval``) is scored whole, at its own size.

Skipped during the sanity check and ``fast_dev_run``. Needs no bpy (banks are pre-rendered:
``python -m data_gen bank``). The model is put in eval mode for the rollout and restored after.
"""

from __future__ import annotations

import time
from pathlib import Path

import lightning.pytorch as pl
import numpy as np
from lightning.pytorch.loggers import WandbLogger
from lightning.pytorch.utilities import rank_zero_only
from typing_extensions import override

from pun_lightning.app.parts import make_oracle
from pun_lightning.avs.backbones import backbone_settings
from pun_lightning.avs.environment import BankEnvironment
from pun_lightning.avs.methods import SelectorParts, first_with, get_method
from pun_lightning.avs.rollout import select_and_score
from pun_lightning.avs.scoring import Scorer
from pun_lightning.avs.selectors import ModelUMaps
from pun_lightning.formats.banks import find_banks
from pun_lightning.plots import save_figure, selection_figure


class AVSRollout(pl.Callback):
    """Args:
    banks: a folder of view banks (validation objects).
    every_n_epochs: roll out on every n-th validation epoch.
    objects: how many banks (the first, sorted by name).
    num_views: views per selection.
    methods: method names (``pun_lightning.avs.methods``).
    score_at: numbers of views at which to score.
    num_candidates: candidates per step.
    seed: selection seed.
    radiance_field: ``RadianceFieldConfig`` settings of the field the retraining methods (``wd``,
        ``activenerf``) train.
    """

    def __init__(self, banks: str, every_n_epochs: int = 5, objects: int = 2, num_views: int = 20,
                 methods: tuple[str, ...] = ("pun", "uniform", "random"), score_at: tuple[int, ...] = (5, 10, 20),
                 num_candidates: int = 512, seed: int = 0, radiance_field: dict | None = None):  # fmt: skip
        for spec in methods:
            get_method(spec)
        backbone_settings("radiance-field", radiance_field)  # unknown keys fail here, not at the first rollout
        self.banks, self.every_n_epochs, self.objects = banks, every_n_epochs, objects
        self.num_views, self.methods, self.score_at = num_views, tuple(methods), tuple(score_at)
        self.num_candidates, self.seed, self.radiance_field = num_candidates, seed, dict(radiance_field or {})
        self._environments = None
        self._model_free: dict[tuple[str, str], tuple[np.ndarray, dict[int, dict[str, float]]]] = {}
        self.last_metrics: dict[str, float] = {}
        self.last_seconds = 0.0
        self.last_reused = 0  # selections of model-free methods taken from the first call

    def _prepare(self):
        if self._environments is None:
            environments = [BankEnvironment(path) for path in find_banks(self.banks)[: self.objects]]
            self._environments = [(env, Scorer(env.eval_views(), *env.mesh(), surface_samples=2000))
                                  for env in environments]  # fmt: skip
        return self._environments

    @override
    @rank_zero_only
    def on_validation_epoch_end(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        if trainer.sanity_checking or trainer.fast_dev_run or trainer.current_epoch % self.every_n_epochs:
            return
        start = time.perf_counter()
        datamodule = trainer.datamodule
        metrics, figures = self.run(ModelUMaps(pl_module, datamodule.input_transform()), datamodule.hparams.nside,
                                    dict(datamodule.hparams))  # fmt: skip
        self.last_seconds = time.perf_counter() - start
        metrics["avs/seconds"] = self.last_seconds
        self.last_metrics = metrics
        for logger in trainer.loggers:
            logger.log_metrics(metrics, step=trainer.global_step)
        self._save_figures(trainer, figures)

    def run(self, model: ModelUMaps, nside: int, data_hparams: dict | None = None):
        """One rollout of every method on every bank with ``model``; returns the metrics (averaged over the
        objects) and the chosen directions per object and method. The oracle maps the model's metric
        at ``nside`` with the dataset's synthesizer (``data_hparams``), as ``evaluate``'s does."""
        needs = {get_method(spec).needs for spec in self.methods}
        oracle = make_oracle(model.metric, nside, data_hparams=data_hparams) if "oracle" in needs else None
        sums: dict[str, list[float]] = {}
        figures = {}
        self.last_reused = 0
        base = SelectorParts(model, oracle, radiance_field=backbone_settings("radiance-field", self.radiance_field))
        for env, scorer in self._prepare():
            parts = base.at_scale(env.object_scale)
            chosen = {}
            for spec in self.methods:
                if (env.name, spec) in self._model_free:
                    directions, scores = self._model_free[env.name, spec]
                    self.last_reused += 1
                else:
                    directions, scores = self._select_and_score(env, scorer, spec, parts)
                chosen[spec] = directions
                for k, values in scores.items():
                    for name in ("psnr", "vis"):
                        sums.setdefault(f"avs/{spec}/{name}@{k}", []).append(values[name])
            figures[env.name] = chosen
        metrics = {key: float(np.mean(values)) for key, values in sums.items()}
        lattice = first_with(self.methods, lattice=True)  # the gap to the uniform lattice, logged per method
        if lattice is not None:
            for spec in self.methods:
                for k in self.score_at:
                    if spec != lattice and f"avs/{spec}/psnr@{k}" in metrics and f"avs/{lattice}/psnr@{k}" in metrics:
                        metrics[f"avs/{spec}/psnr_gap_{lattice}@{k}"] = (
                            metrics[f"avs/{spec}/psnr@{k}"] - metrics[f"avs/{lattice}/psnr@{k}"]
                        )
        return metrics, figures

    def _select_and_score(self, env, scorer, spec: str, parts: SelectorParts):
        """One selection's directions and its scores at ``score_at``; kept when the method is cacheable."""
        run = select_and_score(env, scorer, spec, parts, self.num_views, self.seed, self.num_candidates, self.score_at)
        if get_method(spec).cacheable:
            self._model_free[env.name, spec] = (run.views.directions, run.scores)
        return run.views.directions, run.scores

    def _save_figures(self, trainer: pl.Trainer, figures: dict[str, dict[str, np.ndarray]]) -> None:
        folder = Path(trainer.log_dir or trainer.default_root_dir) / "avs" / f"epoch={trainer.current_epoch:03d}"
        folder.mkdir(parents=True, exist_ok=True)
        paths = []
        for name, chosen in figures.items():
            figure = selection_figure(chosen, f"{name}, epoch {trainer.current_epoch}")
            paths.append(str(save_figure(figure, folder / (name.replace("/", "__") + ".png"), dpi=100)))
        for logger in trainer.loggers:
            if isinstance(logger, WandbLogger):
                logger.log_image(key="avs/selections", images=paths, step=trainer.global_step)
