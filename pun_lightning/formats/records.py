"""JSON records written whole or not at all: a job's or a cell's result, read back on resume.

One home for the two halves (``sweep`` jobs and ``evaluate``'s cells use them): ``write_json_atomic``
writes through a temporary file and a rename, so a killed writer leaves either no record or a whole
one, and two processes writing the same record (two ``evaluate`` stages of one suite each rewrite
its ``banks.json``) each rename a whole file of their own (the temporary name carries the process
id); ``read_record`` reads one back, and sets aside a record that is not a JSON object (cut or
edited outside the program) as ``<name>.corrupt``, kept, not lost, so its job counts as unfinished.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path
from typing import Any


def write_json_atomic(path: Path, value: Any, indent: int = 2) -> None:
    """Write JSON to ``path`` through a temporary file and a rename (never a half-written result).

    The temporary file is ``<name>.<pid>.tmp``: a writer in another process never renames it away.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(value, indent=indent, default=float))
    os.replace(tmp, path)


def set_aside(path: Path, reason: str, who: str, again: str) -> None:
    """Move an unreadable record to ``<name>.corrupt`` (``.corrupt.1``, ... when that is taken) and say so
    on stderr, naming it."""
    aside = path.with_name(path.name + ".corrupt")
    number = 1
    while aside.exists():  # an earlier corruption is kept too: a second one overwrote the first
        aside, number = path.with_name(f"{path.name}.corrupt.{number}"), number + 1
    os.replace(path, aside)
    print(
        f"{who}: {path} is not a readable record ({reason}); kept as {aside.name}, and the job counts as "
        f"unfinished: {again}",
        file=sys.stderr,
    )


def read_record(path: Path, who: str, again: str, keys: tuple[str, ...] = ()) -> dict[str, Any] | None:
    """The record at ``path`` (a JSON object with ``keys``); None when there is none, or when it is
    unreadable, which is set aside (``set_aside``: ``who`` and ``again`` say whose it is and what makes it
    again)."""
    if not path.is_file():
        return None
    try:
        record = json.loads(path.read_text())
        if isinstance(record, dict) and all(key in record for key in keys):
            return record
        reason = (
            f"a JSON {type(record).__name__}, not an object"
            if not isinstance(record, dict)
            else f"lacks {[key for key in keys if key not in record]}"
        )
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        reason = str(error)
    set_aside(path, reason, who, again)
    return None
