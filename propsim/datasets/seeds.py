"""Seeds: many independent clip seeds from one root seed."""

from __future__ import annotations

import numpy as np


def clip_seeds(root: int, n: int) -> list[int]:
    """``n`` independent clip seeds from one root seed (SeedSequence children, as 63-bit ints
    so that ``propsim render --seed`` takes them)."""
    return [int(child.generate_state(1, np.uint64)[0] >> np.uint64(1))
            for child in np.random.SeedSequence(root).spawn(n)]
