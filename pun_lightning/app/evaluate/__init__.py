"""The active-view-selection benchmark (``python -m pun_lightning evaluate``), as a recipe by role.

- ``config``: ``SelectionSettings`` and ``EvaluateConfig``, the typed settings of a run;
- ``objects``: the objects it scores (view banks, rendered where missing, or mesh files);
- ``cells``: one record per scored object, method and seed (``resume``, ``scored_only``);
- ``tasks``: one cell as one task (``score_cell``), what a worker process runs;
- ``run``: ``evaluate`` itself, top to bottom: plan the cells, run the unfinished ones on the
  config's executor (this process, local workers, a Slurm array), write the reports.
"""

from __future__ import annotations

from pun_lightning.app.evaluate.config import DEFAULT_METHODS, SUITE_KEYS, EvaluateConfig, SelectionSettings
from pun_lightning.app.evaluate.objects import prepare_banks
from pun_lightning.app.evaluate.run import evaluate
from pun_lightning.app.evaluate.tasks import score_cell, scorer_for

__all__ = [
    "DEFAULT_METHODS",
    "SUITE_KEYS",
    "EvaluateConfig",
    "SelectionSettings",
    "evaluate",
    "prepare_banks",
    "score_cell",
    "scorer_for",
]
