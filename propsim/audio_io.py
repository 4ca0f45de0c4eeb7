"""Writing files so that an interrupted run never leaves a partial one under its final name."""

from __future__ import annotations

import csv
import io
import json
import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path

import numpy as np
from scipy.io import wavfile

from .errors import UserError


def write_wav(path: Path, samples: np.ndarray, sample_rate: int) -> None:
    """Mono float32 WAV (IEEE float, what soundfile calls subtype FLOAT), written to a temporary
    name and renamed into place. scipy rather than libsndfile writes it, because libsndfile adds
    a PEAK chunk with a timestamp, and the same samples must give the same bytes."""
    with atomic_path(path) as tmp:
        wavfile.write(tmp, int(sample_rate), np.asarray(samples, dtype=np.float32))


def write_json(path: Path, data) -> None:
    with atomic_path(path) as tmp:
        Path(tmp).write_text(json.dumps(data, indent=1) + "\n")


def write_csv(path: Path, rows: list[dict], columns: list[str]) -> None:
    """A table with a header row; every row a dict over ``columns``."""
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    write_text(path, buffer.getvalue())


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


@contextmanager
def new_dataset_folder(out: Path):
    """Yield an empty staging folder (with ``clips/``) beside ``out`` to build a dataset in;
    when the block ends without an error it is renamed to ``out``, else removed: ``out`` is
    either the whole dataset or absent. An ``out`` that holds files is refused."""
    out = Path(out)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise UserError(f"{out}: already exists and is not empty; use another --out folder")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.", suffix=".part"))
        staging.chmod(0o777 & ~umask())  # mkdtemp makes it private; the dataset is not
    except OSError as exc:
        raise UserError(f"{out}: cannot write the output folder: {exc.strerror or exc}") from None
    try:
        (staging / "clips").mkdir()
        yield staging
        if out.exists():
            out.rmdir()  # empty, checked above
        os.replace(staging, out)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
