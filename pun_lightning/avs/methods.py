"""The method registry: every view-selection method, by name, with the traits its callers read.

One entry per method (``register_method``), as timm registers its models: ``make_selector`` builds a
method's selector from the registry, and every list of methods (``evaluate``'s defaults, the methods
``next-view`` accepts, ``--help`` texts, error messages) is a query of it (``list_methods``). No caller
tests a method's name: they read its traits.

A method's traits (``Method``):

- ``needs``: what building it takes. ``"model"``: a trained UPNet's UMaps (``--ckpt``); ``"oracle"``:
  true UMaps from the NUM labels' function (ground truth at the views it chooses); ``"backbone"``: a
  radiance field it retrains on the views so far; ``"truth"``: the evaluation views it is scored on,
  and a field fitted to score them (``greedy-field``, an upper bound); ``"nothing"``.
- ``fixed_set``: it returns one whole set of views (``Selector.fixed_views``) instead of choosing
  step by step; its score is that set's, at its own size (``all-eval``: the 40 evaluation views).
- ``takes_policy``: it runs the PUN policy, so ``name:F+A@τ`` variants exist.
- ``planned``: it plans its whole set at once from the seed (``PlannedSelector.plan``: the reference's
  baselines, ``uniform-rotation``) instead of choosing from the candidates step by step.
- ``budgeted``: its set depends on its size, so it is planned again for each number of views scored
  (``uniform-budget``: a lattice of exactly ``k``); the others are scored by the prefixes of one
  ``num_views`` selection.
- ``sampler``: the candidate sampler it draws from (``pun-polar``: the reference's ``polar_uniform``);
  None: the environment's (evaluate's ``sampler``). Its first view is then its own sampler's.
- ``radius_m``: the camera distance it observes from (the reference's baselines: 2); None: the
  environment's. Any method's spec may set it: ``uniform@r2`` is uniform observed at radius 2,
  ``random-ref@r2.732`` the reference's random draws at the evaluation views' radius.
- ``default``: ``evaluate`` runs it when no ``methods`` are given.
- the reports' roles: ``headline`` (the method the tables lead with and the sweeps' tables compare
  against: ``pun``); ``lattice`` (the spread lattice every gap is measured from: ``uniform``);
  ``coverage`` (a coverage baseline: "the better of" them is a report's strongest training-free
  baseline); ``baseline`` (the reports pair every PUN variant with it); ``wins_reference`` (``wins.md``
  pairs every method with it); ``rotation`` (a random rotation of the lattice: the headroom's draws).
- derived: ``cacheable`` (a training-time rollout may keep its first selection: it does not read the
  model being trained) and ``captures`` (it can choose from a user's own captures, ``next-view``:
  step by step, from images alone).

=====================  ========================================================================
``pun[:F+A[@τ]]``      the PUN policy (``pun_lightning.avs.policy``) on UPNet's predicted UMaps;
                       ``F`` filter, ``A`` aggregation, ``τ`` threshold, e.g. ``pun:small+all@0.1``
``pun-polar[:...]``    PUN on the reference's candidates: polar angle uniform (denser at the poles)
``pun-oracle[:...]``   the same policy on ground-truth UMaps computed at the chosen views by the
                       NUM labels' function (the upper bound of a perfect UPNet)
``random``             a uniformly random candidate
``uniform``            a Fibonacci sphere of ``num_views`` directions, rotated so its first point is
                       the shared first view, visited farthest-first (so every prefix is spread out)
``farthest``           the candidate with the largest minimum angle to the views so far
``all-eval``           the 40 evaluation views themselves (the upper bound; not a selection)
``wd``                 weight-distribution entropy of a radiance field retrained after every view
``activenerf``         ActiveNeRF's variance reduction, same retraining (``retraining``)
``nvf``                NVF's entropy with the field's visibility from the views, same retraining
``uniform-budget``     ``uniform`` told the budget: a lattice of exactly ``k`` views for each ``k`` scored
``uniform-rotation``   a Fibonacci lattice under a random rotation from the seed (the headroom check)
``random-ref``         the reference's random: draws with replacement from the 48 HEALPix directions, radius 2
``tammes-ref``         the reference's discrete Tammes: farthest-point over the 48 from index 0, radius 2
``tammes-ref-continuous`` the reference's Coulomb-repulsion Tammes set (seed 42), radius 2
``fibonacci-ref``      the reference's Fibonacci set, point 0 at +Z, radius 2 (``pun_lightning.avs.plans``)
``cap-lattice``        a budget-aware coverage schedule: a lattice of exactly ``k`` views on a cap around
                       the first view of ``k / 20`` of the sphere (overlapping views at small budgets)
``greedy-field``       of the first 8 candidates, the one whose field fitted with it is best at the
                       evaluation views (an upper bound: ``pun_lightning.avs.greedy_field``)
=====================  ========================================================================
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Callable, Mapping
from typing import Any, Literal

from pun_lightning.avs.backbones import backbone_settings
from pun_lightning.avs.greedy_field import GreedyFieldSelector
from pun_lightning.avs.plans import (
    REFERENCE_RADIUS_M,
    FibonacciReferenceSelector,
    ReferenceRandomSelector,
    TammesContinuousSelector,
    TammesSelector,
    UniformRotationSelector,
)
from pun_lightning.avs.policy import PolicyConfig
from pun_lightning.avs.radiance_field import RadianceFieldConfig
from pun_lightning.avs.retraining import Acquisition, RetrainingSelector
from pun_lightning.avs.selectors import (
    AllEvalSelector,
    CapLatticeSelector,
    FarthestSelector,
    PUNSelector,
    RandomSelector,
    Selector,
    UMapSource,
    UniformSelector,
)
from pun_lightning.geometry import nside_for_num_anchors

Needs = Literal["model", "oracle", "backbone", "truth", "nothing"]
NEEDS_TEXT = {
    "model": "a UPNet checkpoint (--ckpt)",
    "oracle": "ground truth at the views it chooses",
    "backbone": "a radiance field retrained on rendered views",
    "truth": "the evaluation views themselves, and a radiance field fitted to score them",
    "nothing": "nothing",
}


@dataclasses.dataclass(frozen=True)
class SelectorParts:
    """What selectors are built from (each method takes the parts its ``needs`` names).

    Attributes:
        model: UPNet's UMaps (``ModelUMaps``), for methods that need ``model``.
        oracle: true UMaps (``OracleUMaps``), for methods that need ``oracle``.
        policy: PUN policy settings over the defaults (``PolicyConfig`` fields), for ``takes_policy``.
        radiance_field: the field a ``backbone`` method retrains (None: ``RadianceFieldConfig()``).
        checkpoint: where ``model`` came from (selection logs record it).
        data_hparams: the settings of the data the checkpoint was trained on (its ``root`` names the
            dataset whose render settings, scale and synthesizer a mesh file and the oracle take).
    """

    model: UMapSource | None = None
    oracle: UMapSource | None = None
    policy: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    radiance_field: RadianceFieldConfig | None = None
    checkpoint: str | None = None
    data_hparams: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    def at_scale(self, object_scale: float) -> SelectorParts:
        """These parts for one object: the retrained field's box follows its scale unless set
        (``backbones.backbone_settings``, the one rule for every field)."""
        field = backbone_settings("radiance-field", self.radiance_field, object_scale)
        return dataclasses.replace(self, radiance_field=field)


#: ``factory(spec, policy_overrides, parts) -> Selector``: ``spec`` is the full name (``pun:small+all``).
Factory = Callable[[str, dict[str, Any], SelectorParts], Selector]


@dataclasses.dataclass(frozen=True)
class Method:
    """A registered method and its traits (module docstring)."""

    name: str
    factory: Factory
    needs: Needs
    summary: str
    fixed_set: bool = False
    takes_policy: bool = False
    default: bool = False
    budgeted: bool = False
    radius_m: float | None = None
    sampler: str | None = None
    planned: bool = False
    headline: bool = False
    lattice: bool = False
    coverage: bool = False
    baseline: bool = False
    wins_reference: bool = False
    rotation: bool = False

    @property
    def cacheable(self) -> bool:
        """A training-time rollout may keep its first selection: it does not read the model in training."""
        return self.needs != "model"

    @property
    def captures(self) -> bool:
        """It can choose the next view of a user's own captures: step by step, from images alone (not a
        set planned at once, nor a protocol variant bound to a budget, a radius or a sampler)."""
        variant = self.fixed_set or self.planned or self.budgeted or self.radius_m is not None or self.sampler
        return not variant and self.needs in ("model", "nothing")


_REGISTRY: dict[str, Method] = {}
_SPEC = re.compile(
    r"^(?P<method>[a-z0-9-]+)(?::(?P<filter>[a-z-]+)\+(?P<aggregation>[a-z]+)(?:@(?P<threshold>[0-9.]+))?)?"
    r"(?:@r(?P<radius>[0-9]+(?:\.[0-9]+)?))?$"
)


def register_method(method: Method) -> Method:
    """Add ``method`` to the registry (a name is registered once)."""
    if method.name in _REGISTRY:
        raise ValueError(f"method {method.name!r} is already registered")
    if not _SPEC.match(method.name) or ":" in method.name:
        raise ValueError(f"method name {method.name!r}: use lower-case letters, digits and '-'")
    _REGISTRY[method.name] = method
    return method


def unregister_method(name: str) -> None:
    """Remove a method (tests that register a toy method remove it after)."""
    _REGISTRY.pop(name)


def list_methods(**traits: Any) -> list[Method]:
    """The registered methods, in registration order, whose traits equal ``traits``
    (``list_methods(needs="backbone")``, ``list_methods(captures=True)``)."""
    return [method for method in _REGISTRY.values() if all(getattr(method, k) == v for k, v in traits.items())]


def method_names(**traits: Any) -> tuple[str, ...]:
    """The names of ``list_methods(**traits)``."""
    return tuple(method.name for method in list_methods(**traits))


def first_with(specs: list[str], **traits: Any) -> str | None:
    """The first of ``specs`` (exact registered names) whose traits equal ``traits``; None if none."""
    names = method_names(**traits)
    return next((spec for spec in specs if spec in names), None)


def parse_method(spec: str) -> tuple[str, dict[str, Any]]:
    """``pun:small+all@0.1`` → ``("pun", {"filter": "small", "aggregation": "all", "threshold": 0.1})``."""
    match = _SPEC.match(spec)
    if match is None or match["method"] not in _REGISTRY:
        raise ValueError(
            f"method {spec!r}: expected one of {method_names()}, PUN variants as "
            "pun[:<filter>+<aggregation>[@<threshold>]] (e.g. pun:small+all@0.1), and any "
            "method at another camera distance as <method>@r<radius> (e.g. uniform@r2)"
        )
    if match["radius"] is not None and not float(match["radius"]) > 0:
        raise ValueError(f"method {spec!r}: the radius must be a positive distance")
    overrides: dict[str, Any] = {}
    if match["filter"]:
        if not _REGISTRY[match["method"]].takes_policy:
            raise ValueError(f"method {spec!r}: only {list(method_names(takes_policy=True))} take a policy")
        overrides = {"filter": match["filter"], "aggregation": match["aggregation"]}
        if match["threshold"]:
            overrides["threshold"] = float(match["threshold"])
    return match["method"], overrides


def observation_radius(spec: str) -> float | None:
    """The camera distance method ``spec`` observes from: its ``@r<radius>``, else its entry's
    ``radius_m`` (None: the environment's)."""
    parse_method(spec)
    radius = _SPEC.match(spec)["radius"]
    return float(radius) if radius is not None else _REGISTRY[_SPEC.match(spec)["method"]].radius_m


def without_radius(spec: str) -> str:
    """``spec`` without its ``@r<radius>`` (``tammes-ref@r2.732`` → ``tammes-ref``; a policy stays)."""
    parse_method(spec)
    radius = _SPEC.match(spec)["radius"]
    return spec if radius is None else spec[: -len(f"@r{radius}")]


def get_method(spec: str) -> Method:
    """The registered method of a name or variant (``pun:small+all`` → ``pun``)."""
    return _REGISTRY[parse_method(spec)[0]]


def make_selector(spec: str, model_umaps: UMapSource | None = None, oracle: UMapSource | None = None,
                  policy: Mapping[str, Any] | None = None, radiance_field: RadianceFieldConfig | None = None,
                  ) -> Selector:  # fmt: skip
    """A selector from a method name (module docstring); ``policy`` gives the PUN defaults to override,
    ``radiance_field`` the field the retraining baselines train."""
    return selector_from_parts(spec, SelectorParts(model_umaps, oracle, dict(policy or {}), radiance_field))


def selector_from_parts(spec: str, parts: SelectorParts) -> Selector:
    """A selector from a method name and the parts it is built from (``select_and_score``'s way)."""
    name, overrides = parse_method(spec)
    return _REGISTRY[name].factory(spec, overrides, parts)


def describe_methods() -> str:
    """One line per method (``--help``): its name, what it needs, and its summary."""
    return "\n".join(f"{m.name}: {m.summary} (needs {NEEDS_TEXT[m.needs]})" for m in list_methods())


def _pun_factory(source_field: Literal["model", "oracle"]) -> Factory:
    def build(spec: str, overrides: dict[str, Any], parts: SelectorParts) -> Selector:
        source = getattr(parts, source_field)
        if source is None:
            raise ValueError(f"method {spec!r} needs {'a model (--ckpt)' if source_field == 'model' else 'an oracle'}")
        nside_for_num_anchors(source.num_anchors)
        config = PolicyConfig(**{"metric": source.metric, **parts.policy, **overrides})
        return PUNSelector(spec, source, config)

    return build


def _retraining(acquisition: Acquisition) -> Factory:
    """A retraining baseline that scores candidates with ``acquisition`` (``RetrainingSelector``)."""
    return lambda spec, overrides, parts: RetrainingSelector(parse_method(spec)[0], acquisition, parts.radiance_field)


def _plain(cls: Callable[[str], Selector]) -> Factory:
    """A selector that takes nothing but its registered name."""
    return lambda spec, overrides, parts: cls(parse_method(spec)[0])


register_method(Method("pun", _pun_factory("model"), "model", "the PUN policy on UPNet's UMaps",
                       takes_policy=True, default=True, headline=True))  # fmt: skip
register_method(
    Method(
        "pun-polar",
        _pun_factory("model"),
        "model",
        "the PUN policy on UPNet's UMaps, from the reference's polar-uniform candidates",
        takes_policy=True,
        sampler="polar_uniform",
    )
)
register_method(Method("pun-oracle", _pun_factory("oracle"), "oracle", "the PUN policy on true UMaps",
                       takes_policy=True, default=True))  # fmt: skip
register_method(Method("random", _plain(RandomSelector), "nothing", "a uniformly random candidate", default=True,
                       baseline=True, wins_reference=True))  # fmt: skip
register_method(Method("uniform", _plain(UniformSelector), "nothing", "a Fibonacci sphere, visited farthest-first",
                       default=True, lattice=True, coverage=True, baseline=True, wins_reference=True))  # fmt: skip
register_method(Method("farthest", _plain(FarthestSelector), "nothing", "the candidate farthest from the views",
                       default=True, coverage=True, baseline=True))  # fmt: skip
register_method(Method("all-eval", _plain(AllEvalSelector), "nothing", "the 40 evaluation views (upper bound)",
                       fixed_set=True, default=True))  # fmt: skip
register_method(Method("wd", _retraining("entropy"), "backbone", "weight-distribution entropy of a retrained field"))
register_method(Method("activenerf", _retraining("variance_reduction"), "backbone", "ActiveNeRF's variance reduction"))
register_method(Method("nvf", _retraining("nvf_entropy"), "backbone",
                       "NVF's visibility-field entropy of a retrained field"))  # fmt: skip
register_method(
    Method(
        "uniform-budget",
        _plain(UniformSelector),
        "nothing",
        "a Fibonacci lattice of exactly the views scored, visited farthest-first",
        budgeted=True,
        baseline=True,
    )
)
register_method(
    Method(
        "uniform-rotation",
        _plain(UniformRotationSelector),
        "nothing",
        "a Fibonacci lattice under a random rotation from the seed",
        budgeted=True,
        planned=True,
        rotation=True,
    )
)
register_method(
    Method(
        "random-ref",
        _plain(ReferenceRandomSelector),
        "nothing",
        "the reference's random: 48 HEALPix directions drawn with replacement",
        radius_m=REFERENCE_RADIUS_M,
        planned=True,
    )
)
register_method(
    Method(
        "tammes-ref",
        _plain(TammesSelector),
        "nothing",
        "the reference's discrete Tammes: farthest-point over the 48 HEALPix directions",
        radius_m=REFERENCE_RADIUS_M,
        planned=True,
    )
)
register_method(
    Method(
        "tammes-ref-continuous",
        _plain(TammesContinuousSelector),
        "nothing",
        "the reference's Coulomb-repulsion Tammes set",
        budgeted=True,
        radius_m=REFERENCE_RADIUS_M,
        planned=True,
    )
)
register_method(
    Method(
        "fibonacci-ref",
        _plain(FibonacciReferenceSelector),
        "nothing",
        "the reference's Fibonacci set, point 0 at +Z",
        budgeted=True,
        radius_m=REFERENCE_RADIUS_M,
        planned=True,
    )
)
register_method(
    Method(
        "cap-lattice",
        _plain(CapLatticeSelector),
        "nothing",
        "a lattice of exactly the views scored on a cap around the first view that grows with the budget",
        budgeted=True,
    )
)
register_method(
    Method(
        "greedy-field",
        lambda spec, overrides, parts: GreedyFieldSelector(parse_method(spec)[0], parts.radiance_field),
        "truth",
        "of 8 candidates, the one whose fitted field is best at the evaluation views (upper bound)",
    )
)
