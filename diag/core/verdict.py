"""What a detector reports: P(faulty), from class probabilities of any array kind (torch or
numpy), so the torch path and the ONNX Runtime path share one definition."""

from __future__ import annotations


def p_faulty(probs, classes):
    """P(faulty) from class probabilities (last axis over ``classes``): one minus P(healthy),
    whatever the other classes are."""
    return 1.0 - probs[..., list(classes).index("healthy")]
