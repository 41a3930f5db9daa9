"""Typed settings from config mappings: the one place a YAML mapping becomes a dataclass.

``from_mapping(RadianceFieldConfig, {"iterations": 100}, "radiance_field")`` builds the dataclass and
refuses a key it does not have, naming the key (with its full path, ``evaluate.radiance_field.iteratons``),
the known keys and the closest one. A field whose type is itself a dataclass is built the same way
from a nested mapping, so a typo at any depth is refused when the config is read.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

T = TypeVar("T")


#: Set (to anything) to see the traceback of a refusal that a command prints in one line
#: (``python -m pun_lightning fit|validate|test|predict``, ``python -m data_gen``).
TRACEBACK_VARIABLE = "PUN_LIGHTNING_TRACEBACK"


def refusal(command: str, error: BaseException) -> SystemExit:
    """A refusal of bad input as one line naming ``command``; with ``TRACEBACK_VARIABLE`` set, re-raise it."""
    import os

    if os.environ.get(TRACEBACK_VARIABLE):
        raise error
    return SystemExit(f"{command}: {error} ({TRACEBACK_VARIABLE}=1 shows the traceback)")


class SettingsError(ValueError):
    """A config mapping that does not fit its settings class (an unknown key, a value of the wrong kind)."""


@functools.cache
def _field_types(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _dataclass_of(annotation: Any) -> type | None:
    """The dataclass an annotation names (``X`` or ``X | None``), else None."""
    if dataclasses.is_dataclass(annotation) and isinstance(annotation, type):
        return annotation
    for argument in typing.get_args(annotation):
        if dataclasses.is_dataclass(argument) and isinstance(argument, type):
            return argument
    return None


def _join(where: str, key: str) -> str:
    return f"{where}.{key}" if where else key


def unknown_keys(cls: type, keys: Any, where: str) -> None:
    """Refuse keys that are not fields of ``cls``, naming each, the known ones and the nearest."""
    known = [field.name for field in dataclasses.fields(cls)]
    unknown = sorted(set(keys) - set(known))
    if unknown:
        hints = {key: difflib.get_close_matches(key, known, n=1) for key in unknown}
        closest = "; ".join(f"{_join(where, key)}: did you mean {hint[0]!r}?" for key, hint in hints.items() if hint)
        suggestion = f" ({closest})" if closest else ""
        prefix = f"{where}: " if where else ""
        raise SettingsError(f"{prefix}unknown key(s) {unknown}; the keys are {sorted(known)}{suggestion}")


def from_mapping(cls: type[T], data: Mapping[str, Any] | T | None, where: str) -> T:
    """``cls`` from ``data`` (a mapping of its fields, an instance, or None for the defaults); nested
    dataclass fields from nested mappings. ``where`` names the config key in messages."""
    if data is None:
        return cls()
    if isinstance(data, cls):
        return data
    if not isinstance(data, Mapping):
        raise SettingsError(f"{where}: expected a mapping of {cls.__name__} settings, got {data!r}")
    unknown_keys(cls, data, where)
    types = _field_types(cls)
    values = {}
    for key, value in data.items():
        nested = _dataclass_of(types.get(key))
        values[key] = from_mapping(nested, value, _join(where, key)) if nested and isinstance(value, Mapping) else value
    try:
        return cls(**values)
    except TypeError as error:
        raise SettingsError(f"{where}: {error}") from None


def _nested(cls: type, key: str) -> type | None:
    """The settings class of field ``key`` of ``cls``: a dataclass-typed field, or one ``cls.MAPPINGS``
    declares (a mapping of that class's fields); None for a free mapping or a plain value."""
    return _dataclass_of(_field_types(cls).get(key)) or getattr(cls, "MAPPINGS", {}).get(key)


def check_key_path(cls: type, dotted: str, where: str) -> None:
    """Refuse a dotted key (``policy.threshold``, ``radiance_field.iterations``) that does not name a field
    of ``cls`` or of its nested settings, at any depth (free mappings, ``render``, are not looked into)."""
    head, _, rest = dotted.partition(".")
    unknown_keys(cls, [head], where)
    nested = _nested(cls, head)
    if rest and nested is not None:
        check_key_path(nested, rest, _join(where, head))


def check_keys(cls: type, data: Mapping[str, Any], where: str) -> None:
    """Refuse unknown keys of a whole config mapping for ``cls``, nested settings included."""
    unknown_keys(cls, data, where)
    for key, value in data.items():
        nested = _nested(cls, key)
        if nested is not None and isinstance(value, Mapping):
            check_keys(nested, value, _join(where, key))


def to_mapping(settings: Any) -> dict[str, Any]:
    """The plain mapping of a settings dataclass (nested ones too), as a config file would hold it."""
    return dataclasses.asdict(settings)


class ConfigFileError(ValueError):
    """A config file that is not YAML, or a mapping in it that sets one key twice (the message names the
    file, the key and both lines)."""


def duplicate_keys(text: str) -> list[str]:
    """Where a YAML ``text`` sets a key of one mapping twice: ``"key 'seeds' on lines 3 and 5"`` each.

    PyYAML (and jsonargparse, which reads every ``--config`` with it) keeps the last value of a
    repeated key in silence, so ``seeds: [0]`` then ``seeds: [1]`` runs seed 1 only."""
    import yaml

    found = []
    nodes = [node for node in yaml.compose_all(text, Loader=yaml.SafeLoader) if node is not None]
    while nodes:
        node = nodes.pop()
        if isinstance(node, yaml.MappingNode):
            first: dict[str, int] = {}
            for key, value in node.value:
                if isinstance(key, yaml.ScalarNode) and key.value != "<<":
                    line = key.start_mark.line + 1
                    if key.value in first:
                        found.append(f"key {key.value!r} on lines {first[key.value]} and {line}")
                    first.setdefault(key.value, line)
                nodes.append(value)
        elif isinstance(node, yaml.SequenceNode):
            nodes.extend(node.value)
    return found


def read_yaml(path: str | Path) -> Any:
    """The content of a YAML config file; ``ConfigFileError`` naming the file for text that is not YAML and
    for a key set twice in one mapping (``duplicate_keys``)."""
    import yaml

    path = Path(path)
    text = path.read_text()
    try:
        repeated = duplicate_keys(text)
        if repeated:
            raise ConfigFileError(f"{path}: sets a key twice ({'; '.join(repeated)}); keep one")
        return yaml.safe_load(text)
    except yaml.YAMLError as error:
        where = getattr(error, "problem_mark", None)
        line = f" (line {where.line + 1}, column {where.column + 1})" if where is not None else ""
        problem = getattr(error, "problem", None) or str(error).splitlines()[0]
        raise ConfigFileError(f"{path}: not valid YAML{line}: {problem}") from None


def refusing_duplicate_keys(load: Any) -> Any:
    """``load`` (a YAML loader function: jsonargparse's, which reads every ``--config`` file and YAML value of
    the command lines) made to refuse a mapping that sets a key twice, naming the key and both lines,
    instead of keeping the last value; its own reading (its float and timestamp rules) stays. A loader
    already made so is returned as it is. Installed by each command line:
    ``jsonargparse.set_loader("yaml", refusing_duplicate_keys(jsonargparse.get_loader("yaml")), (yaml.YAMLError,))``."""
    import yaml

    if getattr(load, "refuses_duplicate_keys", False):
        return load

    def checked(stream: str) -> Any:
        repeated = duplicate_keys(stream) if isinstance(stream, str) and ":" in stream else []
        if repeated:
            raise yaml.constructor.ConstructorError(None, None, f"a key is set twice ({'; '.join(repeated)}); keep one")
        return load(stream)

    checked.refuses_duplicate_keys = True
    return checked


def check_config_files(argv: list[str]) -> None:
    """Refuse, naming the file, a ``--config FILE`` of a command line that sets a key twice or is not YAML
    (``read_yaml``): jsonargparse reports it without the file's name (``refusing_duplicate_keys`` is
    the check of every other YAML it reads)."""
    for index, item in enumerate(argv):
        value = argv[index + 1] if item == "--config" and index + 1 < len(argv) else None
        if item.startswith("--config="):
            value = item.partition("=")[2]
        if value is not None and Path(value).is_file():
            read_yaml(value)
