"""View selectors behind one interface: given the views so far and this step's candidates, choose the next.

A selector is driven by ``pun_lightning.avs.rollout.rollout``:

1. ``reset(env, num_views)`` before a run;
2. ``fixed_views(env)``: a selector with a fixed set (``all-eval``) returns it and the loop is
   skipped; the others return None (``SelectorBase``);
3. ``observe(views)`` after each new observation (the shared first view included): PUN keeps the
   view, to map it when it next chooses;
4. ``choose(candidates) -> Choice`` for every further view.

The methods, by name, their traits and ``make_selector`` are in ``pun_lightning.avs.methods`` (the
registry); this module holds the selector classes.
"""

from __future__ import annotations

import abc
import dataclasses
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np
import torch

from pun_lightning.avs.environment import Environment
from pun_lightning.avs.policy import PolicyConfig, select
from pun_lightning.geometry import (
    angular_distance,
    cap_lattice,
    fibonacci_sphere,
    minimal_rotation,
    nside_for_num_anchors,
    view_anchors,
)
from pun_lightning.metrics import check_metric
from pun_lightning.timing import Stopwatch
from pun_lightning.views import InputTransform, Views, channels_first


@dataclasses.dataclass
class Choice:
    """The next view: a direction for the environment, or ready-made ``views`` (``all-eval``)."""

    direction: np.ndarray | None
    info: dict[str, Any] = dataclasses.field(default_factory=dict)
    views: Views | None = None


class Selector(Protocol):
    """See the module docstring. ``inference_s`` / ``select_s`` / ``retrain_s`` accumulate the selector's own time."""

    name: str
    inference_s: float
    select_s: float
    retrain_s: float

    def reset(self, env: Environment, num_views: int) -> None: ...

    def fixed_views(self, env: Environment) -> Views | None:
        """The whole set of views, for a selector that does not choose step by step; else None."""
        ...

    def observe(self, views: Views) -> None: ...

    def choose(self, candidates: np.ndarray) -> Choice: ...

    def policy_config(self) -> dict[str, Any] | None:
        """The policy settings a selection log records (None: no policy)."""
        ...


class SelectorBase(abc.ABC):
    """Defaults of the ``Selector`` protocol: keeps the observed directions; no fixed set, no policy."""

    def __init__(self, name: str):
        self.name = name
        self.stopwatch = Stopwatch("inference", "select")
        self.directions: list[np.ndarray] = []

    @property
    def inference_s(self) -> float:
        return self.stopwatch["inference"]

    @property
    def select_s(self) -> float:
        return self.stopwatch["select"]

    @property
    def retrain_s(self) -> float:
        """Seconds retraining a reconstruction (the NeRF baselines; 0 for the others)."""
        return 0.0

    def reset(self, env: Environment, num_views: int) -> None:
        self.env, self.num_views = env, num_views
        self.stopwatch.reset()
        self.directions = []

    def fixed_views(self, env: Environment) -> Views | None:
        return None

    def observe(self, views: Views) -> None:
        self.directions += list(views.directions)

    @abc.abstractmethod
    def choose(self, candidates: np.ndarray) -> Choice:
        """The next view among (C, 3) candidate directions (see ``Selector``)."""

    def policy_config(self) -> dict[str, Any] | None:
        return None


class RandomSelector(SelectorBase):
    """A uniformly random candidate (candidates are already a seeded random draw: take the first)."""

    def choose(self, candidates: np.ndarray) -> Choice:
        return Choice(candidates[0])


class FarthestSelector(SelectorBase):
    """The candidate farthest (largest minimum angle) from every view so far."""

    def choose(self, candidates: np.ndarray) -> Choice:
        with self.stopwatch("select"):
            nearest = angular_distance(candidates, np.stack(self.directions)).min(axis=1)
            index = int(nearest.argmax())
        return Choice(candidates[index], {"min_angle_deg": float(np.degrees(nearest[index]))})


def farthest_first_order(directions: np.ndarray, start: int = 0) -> np.ndarray:
    """An order of ``directions`` starting at ``start``, each next one farthest from those before."""
    angles = angular_distance(directions, directions)
    order = [start]
    nearest = angles[start].copy()
    for _ in range(len(directions) - 1):
        nearest[order] = -1.0
        order.append(int(nearest.argmax()))
        nearest = np.minimum(nearest, angles[order[-1]])
    return np.asarray(order)


class UniformSelector(SelectorBase):
    """A Fibonacci sphere of ``num_views`` points, rotated onto the first view, visited farthest-first."""

    def __init__(self, name: str):
        super().__init__(name)
        self._plan: np.ndarray | None = None

    def reset(self, env: Environment, num_views: int) -> None:
        super().reset(env, num_views)
        self._plan = None

    def choose(self, candidates: np.ndarray) -> Choice:
        if len(self.directions) >= self.num_views:  # a capture session may ask past the plan
            raise ValueError(f"{self.name}: its plan has num_views = {self.num_views} views and all are chosen; plan "
                             "more views (num_views) to go on")  # fmt: skip
        if self._plan is None:
            points = fibonacci_sphere(self.num_views)
            rotated = points @ minimal_rotation(points[0], self.directions[0]).T
            self._plan = rotated[farthest_first_order(rotated)]
        return Choice(self._plan[len(self.directions)])


#: ``cap-lattice``: a budget of this many views or more spreads over the whole sphere; fewer, over a cap of
#: ``k / CAP_FULL_VIEWS`` of its area (5 views: a quarter, a cap of 60° radius). A prior, not yet tuned
#: (studies/instrument: the 5-view sets that scored best were the least spread-out).
CAP_FULL_VIEWS = 20


class CapLatticeSelector(UniformSelector):
    """``cap-lattice``: a budget-aware coverage schedule. A lattice of ``num_views`` points on a cap centred
    on the first view whose area grows with the budget (``geometry.cap_lattice``), so that a small budget's
    views overlap and a large one's cover the sphere; the first view stands for the lattice's point nearest
    the centre, and the rest are visited farthest-first from it. From ``CAP_FULL_VIEWS`` views on it is
    ``uniform-budget``'s lattice."""

    def choose(self, candidates: np.ndarray) -> Choice:
        if len(self.directions) >= self.num_views:
            raise ValueError(f"{self.name}: its plan has num_views = {self.num_views} views and all are chosen; plan "
                             "more views (num_views) to go on")  # fmt: skip
        if self._plan is None:
            points = cap_lattice(self.num_views, CAP_FULL_VIEWS)
            # a cap is centred on the first view, which stands for the point nearest its centre; the whole
            # sphere's lattice has its first point on the first view, as uniform's
            centre = points[0] if self.num_views >= CAP_FULL_VIEWS else np.array([0.0, 0.0, 1.0])
            rotated = points @ minimal_rotation(centre, self.directions[0]).T
            self._plan = rotated[farthest_first_order(rotated)]
        return Choice(self._plan[len(self.directions)])


class AllEvalSelector(SelectorBase):
    """The evaluation views themselves (train-on-test upper bound).

    Where the environment renders at exact poses (``exact_poses``), the evaluation poses are observed
    like any chosen view (``RenderedBankEnvironment``: at the candidates' samples, not the ground
    truth's cleaner ones, which would flatter the bound with cleaner pixels); a bank's are its
    ground-truth renders (a bank view there would snap to the nearest candidate)."""

    def fixed_views(self, env: Environment) -> Views:
        if getattr(env, "exact_poses", False):
            return env.observe_poses(env.eval_views().c2w)
        return env.eval_views()

    def choose(self, candidates: np.ndarray) -> Choice:
        raise RuntimeError(f"{self.name} has a fixed set of views; the rollout uses fixed_views()")


class UMapSource(Protocol):
    """UMaps of observed views: (N, K) tensor in raw metric units (``metric`` gives the direction)."""

    metric: str
    num_anchors: int

    def __call__(self, views: Views, env: Environment) -> torch.Tensor: ...


class PUNSelector(SelectorBase):
    """The PUN policy on UMaps from ``source`` (UPNet predictions, or the oracle's ground truth).

    UMaps are computed when a choice needs them, in one batch for the views observed since the last
    choice: the last view of a run is never mapped (20 views take 19 UMaps), and a view's anchors
    are computed once.
    """

    def __init__(self, name: str, source: UMapSource, policy: PolicyConfig):
        super().__init__(name)
        if policy.metric != source.metric:
            raise ValueError(f"{name}: the policy's metric {policy.metric!r} differs from the UMaps' "
                             f"{source.metric!r}")  # fmt: skip
        self.source, self.policy = source, policy
        self.umaps: list[torch.Tensor] = []
        self.anchors: list[np.ndarray] = []  # each mapped view's anchor directions
        self.pending: list[Views] = []  # observed, not yet mapped

    def reset(self, env: Environment, num_views: int) -> None:
        super().reset(env, num_views)
        self.umaps, self.anchors, self.pending = [], [], []

    def observe(self, views: Views) -> None:
        super().observe(views)
        self.pending.append(views)

    def _map_pending(self) -> None:
        if not self.pending:
            return
        views = Views.concatenate(self.pending)
        self.pending = []
        with self.stopwatch("inference"):
            umaps = self.source(views, self.env)
        self.umaps += list(umaps.detach().to("cpu", torch.float64))
        self.anchors += list(view_anchors(views.directions, nside_for_num_anchors(umaps.shape[1])))

    def choose(self, candidates: np.ndarray) -> Choice:
        self._map_pending()
        with self.stopwatch("select"):
            past = np.stack(self.directions)
            step = select(past, torch.stack(self.umaps), candidates, self.policy, past_anchors=np.stack(self.anchors))
        last = self.umaps[-1]
        info = {"kept": step.kept, "fallback": step.fallback, "score": step.score,
                "umap": {"min": float(last.min()), "max": float(last.max()), "mean": float(last.mean())}}  # fmt: skip
        return Choice(candidates[step.index], info)

    def policy_config(self) -> dict[str, Any]:
        return dataclasses.asdict(self.policy)


class ModelUMaps:
    """UPNet predictions: the model, and the image transform it was trained with.

    ``pun_lightning.app.parts.load_model_umaps`` makes one from a ``fit`` checkpoint.

    Args:
        model: a ``pun_lightning.training.UPNet`` (any module with ``hparams.metric`` and
            ``hparams.num_anchors`` that maps a (B, 3, H, W) batch to (B, K) raw metric values).
        transform: the model's image transform (``NUMDataModule.input_transform()``), run batched on the
            model's device: the one the loaders' ``on_after_batch_transfer`` runs in training.
        fuse_cpu: run a oneDNN-fused TorchScript copy of the model (``UPNet.fused_for_cpu``, one per
            input shape, made on first use): about 20 % faster on the CPU. Only for a model on the
            CPU whose weights no longer change (not the training-time rollout callback).
    """

    def __init__(
        self, model, transform: InputTransform, data_hparams: dict[str, Any] | None = None, fuse_cpu: bool = False
    ):
        self.model, self.transform = model, transform
        self.data_hparams = data_hparams or {}
        self.metric = model.hparams.metric
        self.num_anchors = model.hparams.num_anchors
        if fuse_cpu and model.device.type != "cpu":
            raise ValueError(f"ModelUMaps: fuse_cpu=True needs the model on the CPU, it is on {model.device}")
        self.fuse_cpu = fuse_cpu
        self._fused: dict[tuple[int, ...], Callable[[torch.Tensor], torch.Tensor]] = {}

    def inputs(self, views: Views) -> torch.Tensor:
        """(N, 3, h, w) on the model's device: the views' UPNet images (``Views.image``, what ``input.png``
        holds) transformed."""
        return self.transform(channels_first(views.image).to(self.model.device))

    @torch.no_grad()
    def __call__(self, views: Views, env: Environment) -> torch.Tensor:
        batch = self.inputs(views)
        was_training = self.model.training
        self.model.eval()
        try:
            return self._forward(batch).float().cpu()
        finally:
            self.model.train(was_training)

    def _forward(self, batch: torch.Tensor) -> torch.Tensor:
        if not self.fuse_cpu:
            return self.model(batch)
        shape = tuple(batch.shape)
        if shape not in self._fused:
            self._fused[shape] = self.model.fused_for_cpu(batch)
        return self._fused[shape](batch)


class Labeler(Protocol):
    """The NUM labels' function (``data_gen.labels.UMapLabeler``): ``labeler(view, truth)`` → raw values
    per metric at the K anchors of one view, from the ground truth ``truth`` there."""

    available: tuple[str, ...]

    def __call__(self, view: Views, truth: Views) -> dict[str, torch.Tensor]: ...


class OracleUMaps:
    """Ground-truth UMaps at observed views, as the NUM dataset computes them.

    The view's anchors are observed in the environment (a bank returns its nearest views; the labels
    then target the same poses, so every value compares like with like) and ``labeler`` scores the
    view's single-view synthesis there.

    Args:
        labeler: the labels' function (``Labeler``).
        metric: which of its metrics the maps hold.
        nside: the anchors (12·nside²).
    """

    def __init__(self, labeler: Labeler, metric: str = "psnr", nside: int = 2):
        self.labeler = labeler
        self.metric = check_metric(metric)
        self.nside = nside
        self.num_anchors = 12 * nside * nside
        if metric not in labeler.available:
            raise ValueError(f"pun-oracle: metric {metric!r} is not among the labels' {list(labeler.available)} "
                             "(LPIPS needs local weights: lpips_weights)")  # fmt: skip

    def __call__(self, views: Views, env: Environment) -> torch.Tensor:
        maps = []
        for index in range(len(views)):
            truth = env.observe(view_anchors(views.directions[index : index + 1], self.nside)[0])
            maps.append(self.labeler(views[index], truth)[self.metric])
        return torch.stack(maps)
