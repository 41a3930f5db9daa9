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


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename (``write_json_atomic``'s way): a
    report is never left half-written, and a symbolic link at ``path`` is replaced, not written through."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


#: The marker of an output folder (``claim_output``): which command wrote it.
OUTPUT_MARKER = "pun_lightning_output.json"


class FolderNotOwnedError(ValueError):
    """An output folder that holds files its command did not write (the message names the folder and them)."""


def claim_output(folder: Path, producer: str, names: set[str] | frozenset[str], earlier: bool,
                 mark: bool = True) -> None:  # fmt: skip
    """Make ``folder`` the output folder of ``producer`` (``evaluate``, ``sweep``), or refuse it.

    A folder a command writes reports into holds its marker (``OUTPUT_MARKER``: the producer). A missing
    or empty folder is made ``producer``'s. A folder with the marker of another producer, or without a
    marker but with anything in it, is refused (``FolderNotOwnedError``), never emptied or written into:
    a user's ``table.md`` in ``out_dir`` was overwritten. A folder written before markers existed is
    adopted when ``earlier`` (the caller's sign of its own output: an evaluate's ``cells/``) and every
    entry is one of ``names`` (what ``producer`` writes there; temporary and set-aside files of them too).
    ``mark=False`` only checks: nothing is written (a run that may still be refused checks first).
    """
    marker = folder / OUTPUT_MARKER
    if marker.is_file():
        try:
            recorded = json.loads(marker.read_text()).get("producer")
        except (json.JSONDecodeError, AttributeError, UnicodeDecodeError):
            recorded = None
        if recorded != producer:
            raise FolderNotOwnedError(f"{folder}: an output folder of {recorded!r} ({marker}), not of {producer}; "
                                      "give another out_dir")  # fmt: skip
        return
    if folder.is_symlink() and not folder.exists():
        raise FolderNotOwnedError(f"{folder}: a symbolic link to nothing; give another out_dir")
    entries = sorted(path.name for path in folder.iterdir()) if folder.is_dir() else []
    if folder.exists() and not folder.is_dir():
        raise FolderNotOwnedError(f"{folder}: a file, not a folder; give another out_dir")

    def ours(name: str) -> bool:
        base = name.split(".corrupt")[0]
        base = base.rsplit(".", 2)[0] if base.endswith(".tmp") else base
        return base in names

    foreign = [name for name in entries if not ours(name)]
    if entries and (foreign or not earlier):
        shown = ", ".join((foreign or entries)[:4]) + (" ..." if len(foreign or entries) > 4 else "")
        raise FolderNotOwnedError(f"{folder}: holds files that {producer} did not write ({shown}); nothing was "
                                  "changed: give an empty or new out_dir")  # fmt: skip
    if mark:
        folder.mkdir(parents=True, exist_ok=True)
        write_json_atomic(marker, {"producer": producer, "written_by": "pun-lightning"})
