"""The backbone registry: every reconstruction backbone, by name, with its typed settings and table note.

One entry per backbone (``register_backbone``): its settings dataclass (the ``radiance_field`` /
``nerfstudio`` / ``fused_points`` keys of an evaluate config hold its fields), a factory from those
settings, the note the tables print under their rows, and whether its scene follows the object's scale
(``object_scale`` is then a field of its settings, filled from the environment unless set). A new
backbone is one module (its ``Backbone`` class and settings) and one ``register_backbone`` here; an
entry lacking a part is refused when it is registered, and settings with an unknown key when the
config is read (``backbone_settings``), not after a run.

The hooks ``Scorer`` reads (``needs_eval_views``, ``scores_itself``) are declared by each backbone
class (``pun_lightning.avs.scoring.Backbone``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from typing import Any

from pun_lightning.avs.fused_points import FusedPoints, FusedPointsConfig
from pun_lightning.avs.nerfstudio import NerfstudioBackbone, NerfstudioConfig
from pun_lightning.avs.radiance_field import RadianceFieldBackbone, RadianceFieldConfig
from pun_lightning.avs.scoring import Backbone
from pun_lightning.settings import from_mapping


@dataclasses.dataclass(frozen=True)
class BackboneEntry:
    """A registered backbone.

    Attributes:
        name: the ``backbone`` key's value.
        settings: its settings dataclass.
        factory: settings → ``Backbone``.
        note: what the tables say the reconstruction is.
        key: the evaluate config key that holds its settings (``radiance_field``).
        external: it runs tools outside this package (nerfstudio's commands): a config that names it
            makes one when it is read, so a missing tool fails before any cell runs.
    """

    name: str
    settings: type
    factory: Callable[[Any], Backbone]
    note: str
    key: str
    external: bool = False

    @property
    def follows_object_scale(self) -> bool:
        """Its settings have ``object_scale``: the scene box is sized to the object."""
        return "object_scale" in {field.name for field in dataclasses.fields(self.settings)}


_REGISTRY: dict[str, BackboneEntry] = {}


def register_backbone(entry: BackboneEntry) -> BackboneEntry:
    """Add a backbone (each name once; its settings must be a dataclass and its note non-empty)."""
    if entry.name in _REGISTRY:
        raise ValueError(f"backbone {entry.name!r} is already registered")
    if not dataclasses.is_dataclass(entry.settings) or not callable(entry.factory) or not entry.note:
        raise ValueError(f"backbone {entry.name!r}: an entry needs a settings dataclass, a factory and a note")
    _REGISTRY[entry.name] = entry
    return entry


def unregister_backbone(name: str) -> None:
    """Remove a backbone (tests that register a toy one remove it after)."""
    _REGISTRY.pop(name)


def backbone_names() -> tuple[str, ...]:
    return tuple(_REGISTRY)


def get_backbone(name: str) -> BackboneEntry:
    if name not in _REGISTRY:
        raise ValueError(f"backbone: {name!r} is not one of {list(_REGISTRY)}")
    return _REGISTRY[name]


def backbone_settings(name: str, settings: Mapping[str, Any] | Any | None = None,
                      object_scale: float | None = None) -> Any:  # fmt: skip
    """The typed settings of backbone ``name`` from a mapping or an instance (unknown keys refused by
    name); a backbone whose scene follows the object's scale gets ``object_scale`` unless its settings
    set one."""
    entry = get_backbone(name)
    typed = from_mapping(entry.settings, settings, entry.key)
    if entry.follows_object_scale and object_scale is not None and typed.object_scale is None:
        typed = dataclasses.replace(typed, object_scale=object_scale)
    return typed


def make_backbone(name: str, settings: Mapping[str, Any] | Any | None = None,
                  object_scale: float | None = None) -> Backbone:  # fmt: skip
    """A backbone by name, from its settings (``backbone_settings``)."""
    return get_backbone(name).factory(backbone_settings(name, settings, object_scale))


register_backbone(BackboneEntry(
    "fused-points", FusedPointsConfig, FusedPoints,
    "fused points (the chosen views' RGB-D splatted; pun_lightning.avs.scoring)", "fused_points"))  # fmt: skip
register_backbone(BackboneEntry(
    "radiance-field", RadianceFieldConfig, RadianceFieldBackbone,
    "a radiance field trained from scratch on the chosen views' colour and alpha (pun_lightning.avs.radiance_field)",
    "radiance_field"))  # fmt: skip
register_backbone(BackboneEntry(
    "nerfstudio", NerfstudioConfig, NerfstudioBackbone,
    "an external nerfstudio trained on the chosen views and scored by its ns-eval (pun_lightning.avs.nerfstudio; "
    "no MSE or mesh metrics)", "nerfstudio", external=True))  # fmt: skip
