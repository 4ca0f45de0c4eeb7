"""What a detector reports: P(faulty), from class probabilities of any array kind (torch or
numpy), and the windows an enrolled detector judges a longer clip by, so the torch path and
the ONNX Runtime path share one definition of each."""

from __future__ import annotations


def p_faulty(probs, classes):
    """P(faulty) from class probabilities (last axis over ``classes``): one minus P(healthy),
    whatever the other classes are."""
    return 1.0 - probs[..., list(classes).index("healthy")]


def window_starts(frames: int, size: int) -> list[int]:
    """First frames of the windows of ``size`` that judge a clip of ``frames``: the whole clip
    when it is no longer, else half-overlapping windows, the last one flush with the end."""
    if frames <= size:
        return [0]
    starts = list(range(0, frames - size + 1, max(1, size // 2)))
    if starts[-1] != frames - size:
        starts.append(frames - size)
    return starts
