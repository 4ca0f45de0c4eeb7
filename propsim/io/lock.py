"""Exclusive folder locks: one writer per output folder, a second one refused with one line.

``flock`` on a lock file; the kernel drops the lock when the holder dies (even by kill -9), so
a lock is never stale and the next run may clean up whatever a dead holder left behind.
"""

from __future__ import annotations

import fcntl
import os
from contextlib import contextmanager
from pathlib import Path

from propsim.io.errors import UserError


@contextmanager
def exclusive_lock(lock_file: Path, what: str):
    """Hold an exclusive lock on ``lock_file`` (created if missing) for the block; ``what``
    names the guarded folder in the refusal."""
    lock_file = Path(lock_file)
    try:
        fd = os.open(lock_file, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o666)
    except OSError as exc:
        raise UserError(f"{what}: cannot create the lock file {lock_file}: "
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
