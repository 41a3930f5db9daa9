"""Seeding by name: one rule for every random draw that belongs to a named thing (an object, a category).

``numpy.random.default_rng([seed, name_key(name), ...])`` gives each name its own reproducible stream.
CRC-32, not ``hash()``: Python salts its string hash per process.
"""

from __future__ import annotations

import zlib


def name_key(name: str) -> int:
    """A stable integer for ``name`` (CRC-32 of its UTF-8 bytes)."""
    return zlib.crc32(name.encode("utf-8"))
