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

import yaml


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


def write_bytes(path: Path, data: bytes) -> None:
    """Bytes made in memory, written atomically: what a writer that would otherwise take the
    temporary file's name (``torch.save`` names its zip's records after it) writes instead."""
    with atomic_path(path) as tmp:
        Path(tmp).write_bytes(data)


def yaml_text(data) -> str:
    """``yaml.safe_dump(data, sort_keys=False)``, by libyaml's emitter where PyYAML has it: the
    same text, four times sooner (a fleet writes each member's file and all of them again)."""
    return yaml.dump(data, Dumper=getattr(yaml, "CSafeDumper", yaml.SafeDumper), sort_keys=False)


class atomic_path:
    """Context manager yielding a temporary path beside ``path``; on success it replaces path.

    A failed system call on the temporary file (no folder, a read-only disk, a full one) is
    raised as the same error naming ``path``: the hidden temporary name means nothing to a
    user, the destination is what they chose and can fix."""

    def __init__(self, path: Path):
        self.path = Path(path)

    def __enter__(self) -> str:
        try:
            fd, self.tmp = tempfile.mkstemp(dir=self.path.parent, prefix=f".{self.path.name}.",
                                            suffix=".part")
        except OSError as exc:
            raise self._named(exc) from None
        os.close(fd)
        return self.tmp

    def __exit__(self, kind, value, tb):
        if kind is None:
            try:
                os.chmod(self.tmp, 0o666 & ~umask())  # mkstemp makes it owner-only
                os.replace(self.tmp, self.path)
            except OSError as exc:
                Path(self.tmp).unlink(missing_ok=True)
                raise self._named(exc) from None
            return False
        Path(self.tmp).unlink(missing_ok=True)
        # A write that fails (ENOSPC) names no file, or the temporary one.
        if isinstance(value, OSError) and value.filename in (None, self.tmp):
            raise self._named(value) from None
        return False

    def _named(self, exc: OSError) -> OSError:
        """``exc`` (same class, errno and reason) naming the destination."""
        return OSError(exc.errno, exc.strerror or str(exc), str(self.path))  # errno picks the class


def shown_at(exc: OSError, hidden: Path, shown: Path, whole: bool = False) -> OSError:
    """``exc`` (same class, errno and reason) naming, for each path it names inside the hidden
    staging folder ``hidden``, that path at ``shown`` (``.out.x1y2.part/clips/a.wav`` ->
    ``out/clips/a.wav``), or ``shown`` itself when ``whole`` (a scratch folder whose files all
    become the one output). The staging name means nothing to a user; ``out`` is theirs."""
    names = [_moved(exc.filename, hidden, shown, whole),
             _moved(exc.filename2, hidden, shown, whole)]
    if names == [exc.filename, exc.filename2]:
        return exc
    return OSError(exc.errno, exc.strerror or str(exc), names[0], None, names[1])


def shown_text(text: str, hidden: Path, shown: Path) -> str:
    """A message with the staging folder's name replaced by the destination's."""
    return text.replace(str(hidden), str(shown))


def _moved(name, hidden: Path, shown: Path, whole: bool):
    if not isinstance(name, (str, os.PathLike)):
        return name
    try:
        inside = Path(name).relative_to(hidden)
    except ValueError:
        return name
    return str(shown if whole else shown / inside)


def write_figure(fig, path: Path, **savefig) -> Path:
    """A matplotlib figure saved atomically, its format from the file's suffix."""
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format=path.suffix.lstrip(".") or "png", **savefig)
    return path


def umask() -> int:
    """The process's file-creation mask (reading it means setting it, so set it back)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask
