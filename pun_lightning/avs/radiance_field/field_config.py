"""The radiance field's settings (``RadianceFieldConfig``), the revision of its numerics and its error."""

from __future__ import annotations

import dataclasses

from pun_lightning.geometry import DEFAULT_OBJECT_SCALE

#: The revision of the fit's numerics: raised whenever the same settings give other numbers (evaluate's
#: ``resume`` keeps no cell of another revision). 2: the hull cut to the scene's ball, training on the
#: hull's active voxels only, lookups by ``trilinear`` (2026-12-18); 1: before.
FIELD_REVISION = 2

#: Settings added after cells were first recorded, with the value that leaves the fit as it was: a
#: record leaves them out at that value (``recorded``), so the cells scored before they existed stay
#: comparable, and a cell scored with another value is not.
ADDED_SETTINGS = {"lr_final": None, "steps_per_view": None}


def recorded(settings: dict) -> dict:
    """A ``RadianceFieldConfig``'s settings as a record keeps them: ``ADDED_SETTINGS`` at their value left out."""
    return {key: value for key, value in settings.items() if ADDED_SETTINGS.get(key, object()) != value}


@dataclasses.dataclass(frozen=True)
class RadianceFieldConfig:
    """Settings of the radiance-field backbone (the ``radiance_field`` key of evaluate / select configs).

    Args:
        resolution: voxels per side of the final grid.
        coarse_resolution: voxels per side for the first ``coarse_fraction`` of the steps of a fit
            from scratch (equal to ``resolution``: no coarse stage).
        coarse_fraction: share of the steps at the coarse resolution.
        iterations: Adam steps of a fit from scratch.
        iterations_per_view: steps per added view of a warm-started fit (``fit(views, init=...)``).
        steps_per_view: a fit from scratch runs at least this many steps per training view,
            ``max(iterations, steps_per_view × views)``, so that each view's pixels are drawn about as
            often at 40 views as at 20 (the instrument issue's "steps grow with the number of views");
            None: ``iterations`` whatever the views (not yet measured: studies/instrument/README.md).
        rays_per_step: rays per Adam step, drawn from the pixels the views' hull reaches.
        step_ratio: distance between samples along a ray, in voxels of the current grid.
        lr: Adam's learning rate for the grid.
        lr_final: the rate decays geometrically from ``lr`` to this over each training stage (the coarse
            steps, the fine steps, a warm start's steps); None: ``lr`` throughout (the first verdict's
            fits). Adam moves every value by about the rate a step, so a constant 0.3 leaves the grid
            jittering at the end: on a validation object at 20 views a decay to 0.03 gave +1.5 dB at
            the training poses and +1.0 at the evaluation views for the same steps
            (studies/instrument/README.md).
        density_shift: added to the density channel before the softplus, so the untrained field is
            transparent (α ≈ 3·10⁻⁴ per sample): hull voxels no training ray reaches stay empty
            instead of rendering as grey haze.
        opacity_weight: weight of the squared error between rendered opacity and the views' alpha.
        tv_weight: weight of the total variation of the grid (mean squared neighbour difference).
        sh_degree: 0 (view-independent colour), 1 or 2 (4 or 9 spherical-harmonic coefficients per
            channel: view-dependent colour, for highlights).
        sh_step: the coefficients above degree 0 enter the colour multiplied by this. Adam moves every
            value by about ``lr`` a step whatever its gradient, so this is their learning rate relative
            to ``lr`` (at 1 they swing the colour of a voxel from view to view and overfit the views).
        sh_weight: weight of the mean square of the coefficients above degree 0 (a penalty that keeps
            colour view-independent where the views do not ask otherwise; 0: none).
        hull: carve empty space from the views' masks (False: the whole box is sampled).
        hull_resolution: voxels per side of the hull grid.
        hull_alpha: a view sees background where its alpha, dilated by one pixel, is below this.
        hull_votes: a voxel is carved when at least this many of the views that see it see background
            there (1: any view, the classic visual hull; more: a consensus, so that a thin part that a
            few views miss through partial pixel coverage is not carved).
        hull_fraction: and when at least this share of the views that see it do (0: no share asked),
            so the consensus grows with the number of views.
        prune_alpha: after the coarse stage, hull voxels whose density stops less than this fraction
            of the light per sample step leave the hull (0: no pruning); warm starts do not prune.
        prune_dilation: voxels kept around every voxel above ``prune_alpha``.
        box_margin: the scene box's half-side as a multiple of half the object's diagonal.
        object_scale: the object's bounding-box diagonal in world units (``objects.scale``); None: the
            object's own, which ``evaluate``, ``select`` and the rollout callback fill in from the
            environment (a bank's ``object_scale``, a mesh file's scale;
            ``pun_lightning.avs.backbones.backbone_settings``), and the default framing
            (``DEFAULT_OBJECT_SCALE``) for a field built outside one.
        render_batch: rays per forward pass when rendering (bounds memory).
        device: torch device of the field (``cpu``, ``cuda``).
        seed: seeds ray batches and sample jitter (a fit is deterministic on one machine).
    """

    resolution: int = 64
    coarse_resolution: int = 32
    coarse_fraction: float = 0.4
    iterations: int = 300
    iterations_per_view: int = 40
    steps_per_view: int | None = None
    rays_per_step: int = 2048
    step_ratio: float = 1.0
    lr: float = 0.3
    lr_final: float | None = None
    density_shift: float = -8.0
    opacity_weight: float = 1.0
    tv_weight: float = 0.2
    sh_degree: int = 0
    sh_step: float = 1.0
    sh_weight: float = 0.0
    hull: bool = True
    hull_resolution: int = 64
    hull_alpha: float = 0.5
    hull_votes: int = 1
    hull_fraction: float = 0.0
    prune_alpha: float = 1e-3
    prune_dilation: int = 2
    box_margin: float = 1.05
    object_scale: float | None = None
    render_batch: int = 32_768
    device: str = "cpu"
    seed: int = 0

    def __post_init__(self) -> None:
        checks = {
            "resolution": self.resolution >= 4,
            "coarse_resolution": 4 <= self.coarse_resolution <= self.resolution,
            "coarse_fraction": 0.0 <= self.coarse_fraction < 1.0,
            "iterations": self.iterations >= 1,
            "iterations_per_view": self.iterations_per_view >= 0,
            "steps_per_view": self.steps_per_view is None or self.steps_per_view >= 1,
            "rays_per_step": self.rays_per_step >= 1,
            "step_ratio": self.step_ratio > 0,
            "lr": self.lr > 0,
            "lr_final": self.lr_final is None or 0 < self.lr_final <= self.lr,
            "opacity_weight": self.opacity_weight >= 0,
            "tv_weight": self.tv_weight >= 0,
            "sh_degree": self.sh_degree in (0, 1, 2),
            "sh_weight": self.sh_weight >= 0,
            "sh_step": self.sh_step > 0,
            "hull_resolution": self.hull_resolution >= 4,
            "hull_alpha": 0.0 < self.hull_alpha <= 1.0,
            "hull_votes": self.hull_votes >= 1,
            "hull_fraction": 0.0 <= self.hull_fraction <= 1.0,
            "prune_alpha": 0.0 <= self.prune_alpha < 1.0,
            "prune_dilation": self.prune_dilation >= 0,
            "box_margin": self.box_margin >= 1.0,
            "object_scale": self.object_scale is None or self.object_scale > 0,
            "render_batch": self.render_batch >= 1,
        }
        bad = [name for name, ok in checks.items() if not ok]
        if bad:
            raise ValueError("radiance_field: invalid " + ", ".join(f"{name}={getattr(self, name)!r}" for name in bad))

    @property
    def half_side(self) -> float:
        scale = DEFAULT_OBJECT_SCALE if self.object_scale is None else self.object_scale
        return self.box_margin * scale / 2.0

    @property
    def channels(self) -> int:
        return 1 + 3 * (self.sh_degree + 1) ** 2


class RadianceFieldError(ValueError):
    """A fit that cannot give a field: views with empty masks, a non-finite loss, a field left empty."""
