"""Config files as every command line reads them: a key set twice is refused, naming the file and the lines.

PyYAML, and jsonargparse (which reads every ``--config`` of ``fit``, ``select``, ``evaluate`` and
``python -m data_gen``) with it, keep the last of two values of one key in silence. ``check_command_line``
refuses a ``--config`` file that does so, naming it, before the parser reads it, and makes jsonargparse
refuse it in any other YAML it reads (a YAML value on the command line, a nested config file), naming
the key and the lines (``pun_lightning.settings.duplicate_keys``).
"""

from __future__ import annotations

import jsonargparse
import yaml

from pun_lightning.settings import check_config_files, refusing_duplicate_keys


def check_command_line(argv: list[str]) -> None:
    """Refuse a ``--config`` of ``argv`` that is not YAML or sets a key twice (``ConfigFileError`` naming the
    file), and make jsonargparse refuse a key set twice in whatever else it reads."""
    jsonargparse.set_loader("yaml", refusing_duplicate_keys(jsonargparse.get_loader("yaml")), (yaml.YAMLError,))
    check_config_files(argv)
