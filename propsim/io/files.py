"""Atomic file writes: an interrupted run never leaves a partial file under its final name.

Every writer goes through ``atomic_path``: a temporary name beside the target, renamed into
place only when the write has finished.
"""

from __future__ import annotations

import csv
import io
import json
import os
import tempfile
from pathlib import Path


def write_json(path: Path, data) -> None:
    with atomic_path(path) as tmp:
        Path(tmp).write_text(json.dumps(data, indent=1) + "\n")


FORMULA_STARTS = ("=", "+", "-", "@")


def write_csv(path: Path, rows: list[dict], columns: list[str]) -> None:
    """A table with a header row; every row a dict over ``columns``. Text that a spreadsheet
    would run as a formula is escaped (``escape_cell``)."""
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    writer.writerows({k: escape_cell(v) for k, v in row.items()} for row in rows)
    write_text(path, buffer.getvalue())


def escape_cell(value):
    """A leading quote before text starting with = + - @ (a file or folder name such as
    ``=HYPERLINK(...)``), so a spreadsheet shows it instead of running it. Numbers, negative
    ones included, are left alone; ``unescape_cell`` undoes it on reading."""
    if not isinstance(value, str) or not value.startswith(FORMULA_STARTS + ("'",)):
        return value
    try:
        float(value)
        return value
    except ValueError:
        return "'" + value


def unescape_cell(value):
    """The text ``escape_cell`` was given."""
    if (isinstance(value, str) and value.startswith("'")
            and value[1:].startswith(FORMULA_STARTS + ("'",))):
        return value[1:]
    return value


def write_text(path: Path, text: str) -> None:
    with atomic_path(path) as tmp:
        Path(tmp).write_text(text)


class atomic_path:
    """Context manager yielding a temporary path beside ``path``; on success it replaces path."""

    def __init__(self, path: Path):
        self.path = Path(path)

    def __enter__(self) -> str:
        fd, self.tmp = tempfile.mkstemp(dir=self.path.parent, prefix=f".{self.path.name}.",
                                        suffix=".part")
        os.close(fd)
        return self.tmp

    def __exit__(self, kind, value, tb):
        if kind is None:
            os.chmod(self.tmp, 0o666 & ~umask())  # mkstemp makes it owner-only
            os.replace(self.tmp, self.path)
        else:
            Path(self.tmp).unlink(missing_ok=True)
        return False


def umask() -> int:
    """The process's file-creation mask (reading it means setting it, so set it back)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask
