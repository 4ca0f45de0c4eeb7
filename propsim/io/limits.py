"""What the machine can hold: free memory and disk, and a refusal before a job that would not
fit is started (instead of swapping, or a full disk halfway through)."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from propsim.io.errors import UserError

GB = 1e9


def available_memory_bytes() -> float:
    """MemAvailable from /proc/meminfo; infinite where it cannot be read (not Linux)."""
    try:
        with open("/proc/meminfo") as handle:
            for line in handle:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024
    except OSError:
        pass
    return float("inf")


def free_disk_bytes(path: Path) -> float:
    """Free bytes on the file system that holds ``path`` (or its nearest existing parent)."""
    path = Path(path).absolute()
    while not path.exists() and path != path.parent:
        path = path.parent
    try:
        return float(shutil.disk_usage(path).free)
    except OSError:
        return float("inf")


def check_fits(need_bytes: float, have_bytes: float, what: str, advice: str) -> None:
    """Refuse with one line when ``need_bytes`` is more than ``have_bytes``."""
    if need_bytes > have_bytes:
        raise UserError(f"{what} needs about {need_bytes / GB:.3g} GB, but only "
                        f"{have_bytes / GB:.3g} GB is free; {advice}")


def max_workers() -> int:
    """More processes than a few per core only thrash."""
    return 4 * (os.cpu_count() or 1)
