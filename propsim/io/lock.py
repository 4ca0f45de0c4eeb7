"""Exclusive folder locks: one writer per output folder, a second one refused with one line.

``flock`` on the folder itself, through a descriptor of the directory: nothing is written to
disk, so a finished folder holds only what its contract names, and the kernel drops the lock
when the holder dies (even by kill -9), so a lock is never stale and the next run may clean up
whatever a dead holder left behind.
"""

from __future__ import annotations

import fcntl
import os
from contextlib import contextmanager
from pathlib import Path

from propsim.io.errors import UserError


@contextmanager
def exclusive_lock(folder: Path, what: str):
    """Hold an exclusive lock on the existing ``folder`` for the block; ``what`` names the
    guarded folder in the refusal."""
    folder = Path(folder)
    try:
        fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
    except OSError as exc:
        raise UserError(f"{what}: cannot open {folder} to lock it: "
                        f"{exc.strerror or exc}") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise UserError(f"{what}: another run is writing this folder now; wait for it or "
                            f"use another folder") from None
        yield
    finally:
        os.close(fd)  # closing drops the lock
