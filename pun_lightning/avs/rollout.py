"""One selection run (object × method × seed) and its replayable JSON log.

Every method of a run sees the same views of chance: the candidates of step ``t`` are
``env.candidates(num_candidates, numpy.random.default_rng([seed, name_key(env.name), t]))`` and
the first view is the first candidate of step 0. The object's key (``pun_lightning.seeding``) gives each
object its own draws: with the seed alone, every object of a benchmark got the same candidates, so
``random`` (the first candidate) and ``uniform`` (rotated onto the first view) chose one view set
per seed for all objects, and a benchmark's baselines rested on as many draws as it had seeds.

A log records the chosen poses (``c2w`` as observed: a bank returns its
nearest view), the requested directions, the seed, what the selector saw at each step (kept
candidates, whether the filter fell back, UMap statistics) and the time spent, kept apart:
``select_s`` (policy compute), ``render_s`` (observations), ``inference_s`` (UMaps: UPNet, or
synthesis for the oracle) and ``retrain_s`` (retraining the radiance field: the ``wd`` / ``activenerf``
baselines; 0 for the others).
A step's times are those spent choosing its view and observing it: PUN maps the views it has seen
when it chooses, so step t's ``inference_s`` is the UMap of view t − 1.
``evaluate`` scores logs without selecting again (``replay``).

``select_and_score`` is the one loop of a selection and its score, which ``evaluate``, ``select`` and
the training-time ``AVSRollout`` all run: build the method's selector (``methods.make_selector``),
roll it out (or replay a log), score the prefixes (``score_prefixes``).
"""

from __future__ import annotations

import dataclasses
import json
import resource
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from pun_lightning.avs.environment import Environment, MethodEnvironment
from pun_lightning.avs.methods import (
    SelectorParts,
    get_method,
    make_selector,
    observation_radius,
    selector_from_parts,
)
from pun_lightning.avs.scoring import Scorer
from pun_lightning.avs.selectors import Selector
from pun_lightning.formats.records import write_json_atomic
from pun_lightning.seeding import name_key
from pun_lightning.views import Views

LOG_FORMAT_VERSION = 1
NUM_CANDIDATES = 512
NUM_VIEWS = 20


@dataclasses.dataclass
class SelectionLog:
    """A selection's record (JSON via ``to_dict`` / ``from_dict``)."""

    object: str
    method: str
    seed: int
    environment: dict[str, Any]
    num_candidates: int
    steps: list[dict[str, Any]]
    timings: dict[str, float]
    policy: dict[str, Any] | None = None
    checkpoint: str | None = None
    resources: dict[str, float] = dataclasses.field(default_factory=dict)

    @property
    def c2w(self) -> np.ndarray:
        return np.asarray([step["c2w"] for step in self.steps], dtype=np.float64)

    @property
    def fallbacks(self) -> int:
        return sum(bool(step.get("fallback")) for step in self.steps)

    def to_dict(self) -> dict[str, Any]:
        return {"format_version": LOG_FORMAT_VERSION, **dataclasses.asdict(self), "fallbacks": self.fallbacks}

    @classmethod
    def from_dict(cls, data: dict[str, Any], where: str = "log") -> SelectionLog:
        if data.get("format_version") != LOG_FORMAT_VERSION:
            raise ValueError(f"{where}: format_version {data.get('format_version')!r}, expected {LOG_FORMAT_VERSION}")
        fields = {field.name for field in dataclasses.fields(cls)}
        required = [f.name for f in dataclasses.fields(cls)
                    if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]  # fmt: skip
        missing = sorted(name for name in required if name not in data)
        if missing:
            raise ValueError(f"{where}: selection log lacks {missing}")
        return cls(**{key: value for key, value in data.items() if key in fields})

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        write_json_atomic(path, self.to_dict(), indent=1)
        return path

    @classmethod
    def load(cls, path: str | Path) -> SelectionLog:
        path = Path(path)
        try:
            data = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as error:
            raise ValueError(f"{path}: cannot read selection log ({error})") from error
        return cls.from_dict(data, str(path))


def log_name(object_name: str, method: str, seed: int) -> str:
    """File name of a log: ``<category>__<instance>__<method>__s<seed>.json`` (no slashes or colons)."""
    safe = lambda text: "".join(c if c.isalnum() or c in "-_.+@" else "-" for c in text)  # noqa: E731
    return f"{safe(object_name.replace('/', '__'))}__{safe(method)}__s{seed}.json"


def candidate_set(env: Environment, seed: int, step: int, count: int = NUM_CANDIDATES) -> np.ndarray:
    """The candidates every method sees at ``step`` of a run of ``env``'s object with ``seed``."""
    return env.candidates(count, np.random.default_rng([seed, name_key(env.name), step]))


def plan_rng(env: Environment, seed: int, method: str) -> np.random.Generator:
    """The draws of a planned method (``random-ref``, ``uniform-rotation``) on ``env``'s object with ``seed``:
    their own stream, apart from the candidates'."""
    return np.random.default_rng([seed, name_key(env.name), name_key(method)])


def peak_rss_mb() -> float:
    """The process's peak resident memory so far (Linux reports KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


#: A candidate within this angle of a view the selection holds is not offered (``unheld``): a bank's
#: candidates are its own view directions, so a view already chosen was offered, and taken, again.
HELD_DEG = 0.01


def unheld(candidates: np.ndarray, held: Views) -> np.ndarray:
    """The (N, 3) candidates that would not observe a view of ``held`` again: those farther than
    ``HELD_DEG`` from the direction of every held view (its camera centre's, seen from the origin)."""
    centres = np.asarray(held.c2w, np.float64)[:, :3, 3]
    directions = centres / np.linalg.norm(centres, axis=1, keepdims=True)
    candidates = np.asarray(candidates, np.float64)
    unit = candidates / np.linalg.norm(candidates, axis=1, keepdims=True)
    return candidates[(unit @ directions.T).max(axis=1) < np.cos(np.radians(HELD_DEG))]


def rollout(env: Environment, selector: Selector, num_views: int = NUM_VIEWS, seed: int = 0,
            num_candidates: int = NUM_CANDIDATES, progress: bool = False,
            distinct: bool = True) -> tuple[SelectionLog, Views]:  # fmt: skip
    """Select ``num_views`` views of ``env`` with ``selector``; returns the log and the observed views.

    ``num_views`` is at most ``env.max_views()`` (a bank's distinct views) and ``num_candidates`` at
    least 1; ``progress`` shows a bar over the steps. ``distinct``: a step's candidates that would
    observe a view the selection already holds are dropped before the selector sees them
    (``unheld``), so no method chooses a view twice; False is the earlier rule, under which the
    first verdict's cells were scored (studies/verdict).
    """
    if not 1 <= num_views <= env.max_views():
        raise ValueError(f"{env.name}: num_views must be in 1..{env.max_views()} (this environment's distinct "
                         f"views), got {num_views}")  # fmt: skip
    if num_candidates < 1:
        raise ValueError(f"num_candidates must be at least 1, got {num_candidates}")
    if torch.cuda.is_available():
        torch.cuda.reset_peak_memory_stats()
    start, render_start = time.perf_counter(), env.render_s
    selector.reset(env, num_views)
    steps: list[dict[str, Any]] = []
    fixed = selector.fixed_views(env)
    plan = getattr(selector, "plan", None)  # a planned selector (``avs.plans``): its whole set at once
    if fixed is not None:
        observed = fixed
        selector.observe(observed)
        for index in range(len(observed)):
            steps.append(_step(index, observed.directions[index], observed.c2w[index], {}, 0.0, 0.0, 0.0))
    elif plan is not None:
        directions = plan(num_views, plan_rng(env, seed, selector.name))
        observed = env.observe(directions)
        selector.observe(observed)
        for index in range(len(observed)):
            steps.append(_step(index, directions[index], observed.c2w[index], {}, 0.0, 0.0, 0.0))
    else:
        first = candidate_set(env, seed, 0, num_candidates)[0]
        parts = [_observe(env, selector, first, None, steps, 0, {}, 0.0, 0.0)]
        steps_left = range(1, num_views)
        if progress:
            from tqdm import tqdm

            steps_left = tqdm(steps_left, desc=f"{env.name} {selector.name}", unit="view", initial=1, total=num_views)
        for step in steps_left:
            candidates = candidate_set(env, seed, step, num_candidates)
            if distinct:
                candidates = unheld(candidates, Views.concatenate(parts))
                if not len(candidates):
                    raise ValueError(f"{env.name}: step {step}: every one of the {num_candidates} candidates is a "
                                     "view the selection holds; use more candidates (num_candidates)")  # fmt: skip
            select_before, inference_before = selector.select_s, selector.inference_s
            choice = selector.choose(candidates)
            spent = (selector.select_s - select_before, selector.inference_s - inference_before)
            parts.append(_observe(env, selector, choice.direction, choice.views, steps, step, choice.info, *spent))
        observed = Views.concatenate(parts)
    timings = {
        "select_s": selector.select_s,
        "render_s": env.render_s - render_start,
        "inference_s": selector.inference_s,
        "retrain_s": selector.retrain_s,
        "total_s": time.perf_counter() - start,
    }
    resources = {"peak_rss_mb": peak_rss_mb()}
    if torch.cuda.is_available():
        resources["peak_gpu_mb"] = torch.cuda.max_memory_allocated() / 2**20
    log = SelectionLog(env.name, selector.name, seed, env.describe(), num_candidates, steps, timings,
                       policy=selector.policy_config(), resources=resources)  # fmt: skip
    return log, observed


def _observe(env, selector, direction, views, steps, index, info, select_s, choose_inference_s) -> Views:
    """Observe a chosen view; a step's times are those of choosing it and of observing it."""
    render_before, inference_before = env.render_s, selector.inference_s
    observed = views if views is not None else env.observe(np.asarray(direction)[None])
    render_s = env.render_s - render_before
    selector.observe(observed)
    steps.append(_step(index, direction, observed.c2w[0], info, select_s, render_s,
                       choose_inference_s + selector.inference_s - inference_before))  # fmt: skip
    return observed


def _step(index, requested, c2w, info, select_s, render_s, inference_s) -> dict[str, Any]:
    return {"step": index, "requested": np.asarray(requested, float).tolist(), "c2w": np.asarray(c2w).tolist(),
            **info, "select_s": select_s, "render_s": render_s, "inference_s": inference_s}  # fmt: skip


def replay(log: SelectionLog, env: Environment) -> Views:
    """The observations of a logged selection (its poses, re-observed in ``env``).

    A bank environment returns the same bank views; a Blender one renders the logged poses.
    """
    if get_method(log.method).fixed_set:  # a fixed set is the selector's own (all-eval: the evaluation views)
        return make_selector(log.method).fixed_views(env)
    return env.observe_poses(log.c2w)


def score_prefixes(spec: str, score_at: Sequence[int], count: int) -> list[int]:
    """The numbers of views at which a selection of ``count`` views is scored: those of ``score_at`` up to
    ``count``; a fixed set (``all-eval``) only whole."""
    return [count] if get_method(spec).fixed_set else [k for k in score_at if k <= count]


@dataclasses.dataclass
class ScoredSelection:
    """A selection (its log and observed views) and its scores at each prefix (``Scorer.score``)."""

    log: SelectionLog
    views: Views
    scores: dict[int, dict[str, float]]
    score_s: float


def select_and_score(
    env: Environment,
    scorer: Scorer | None,
    spec: str,
    parts: SelectorParts,
    num_views: int = NUM_VIEWS,
    seed: int = 0,
    num_candidates: int = NUM_CANDIDATES,
    score_at: Sequence[int] = (NUM_VIEWS,),
    log: SelectionLog | None = None,
    progress: bool = False,
    distinct: bool = True,
) -> ScoredSelection:
    """Select with method ``spec`` (built from ``parts``) and score the prefixes of ``score_at`` (none
    without a ``scorer``); with ``log``, its views are observed again (``replay``) instead of
    selecting. The log records ``parts.checkpoint`` when the method reads the model.

    A method with its own radius (``methods.observation_radius``) or candidate sampler (its entry's
    ``sampler``) sees the environment through ``MethodEnvironment``. A
    ``budgeted`` method is selected again for each smaller number of views scored, and each set is
    scored whole; the log returned is its ``num_views`` one (the smaller ones are planned again on
    replay: they depend on nothing but the seed). ``distinct``: no view is chosen twice (``rollout``)."""
    radius, sampler = observation_radius(spec), get_method(spec).sampler
    if radius is not None and abs(radius - env.radius_m) < 1e-3:
        radius = None
    if radius is not None or sampler is not None:
        env = MethodEnvironment(env, radius, sampler)
    if log is None:
        selector = selector_from_parts(spec, parts)
        log, views = rollout(env, selector, num_views, seed, num_candidates, progress=progress, distinct=distinct)
        log.checkpoint = parts.checkpoint if get_method(spec).needs == "model" else None
    else:
        views = replay(log, env)
    clock = time.perf_counter()
    prefixes = score_prefixes(spec, score_at, len(views))
    if scorer is None or not prefixes:
        scores = {}
    elif get_method(spec).budgeted:
        scores = {}
        for k in prefixes:
            chosen = (
                views
                if k == len(views)
                else rollout(env, selector_from_parts(spec, parts), k, seed, num_candidates, distinct=distinct)[1]
            )
            scores[k] = scorer.score(chosen, [k])[k]
    else:
        scores = scorer.score(views, prefixes)
    return ScoredSelection(log, views, scores, time.perf_counter() - clock)
