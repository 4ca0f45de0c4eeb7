"""What a maker of data left out, said once: one line of counts and reasons, details in a file.

A maker (``diag import``, ``diag inject``, the real experiment) meets files or clips it cannot
use. Listing each on the console buries the one line that matters; saying nothing hides that
the folder is smaller than asked. So the console gets one line, with how many were left out of
how many and why, most common reason first; every file and its reason goes into the folder's
``dataset.yaml``.
"""

from __future__ import annotations

import re
from collections import Counter
from collections.abc import Sequence


def reason_kind(reason: str) -> str:
    """A reason without its file-specific numbers and parentheses, so like reasons count as one."""
    kind = re.sub(r"\s*\([^)]*\)", "", reason)
    kind = re.sub(r"-?\d+(\.\d+)?", "N", kind)
    return kind.split(":")[0].strip() or reason


def drops_line(dropped: Sequence[tuple[str, str]], total: int, what: str,
               details: str = "") -> str:
    """'left out 34 of 48 clips: 30 no label, 4 silent (every one in DIR/dataset.yaml)'."""
    if not dropped:
        return ""
    kinds = Counter(reason_kind(reason) for _, reason in dropped)
    reasons = ", ".join(f"{n} {kind}" for kind, n in kinds.most_common())
    where = f" (each one in {details})" if details else ""
    return f"left out {len(dropped)} of {total} {what}: {reasons}{where}"
