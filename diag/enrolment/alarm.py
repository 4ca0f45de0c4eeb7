"""The streaming alarm of an enrolled drone, set on that drone's own held-out healthy sound.

The enrolment windows step by the streaming detector's hop, so each flight's held-out
log-odds (every window judged by a Gaussian that never saw its fold) are the stream ``diag
watch`` would see on it. The CUSUM threshold is ``MARGIN`` times the highest statistic any of
those healthy streams reached, and never under the rule's default: a margin over what was
heard, not a measured false-alarm rate (minutes of audio cannot measure one per hour).
"""

from __future__ import annotations

import numpy as np

from diag.online.rules import Cusum

MARGIN = 2.0


def healthy_peak(log_odds: np.ndarray, recording: np.ndarray) -> float:
    """The highest CUSUM statistic (drift 0) over each flight's (``recording``'s) stream of
    log-odds."""
    rule = Cusum()
    probabilities = 1.0 / (1.0 + np.exp(-np.asarray(log_odds, dtype=np.float64)))
    peaks = [rule.statistics(probabilities[recording == r]).max() for r in np.unique(recording)]
    return float(max(peaks, default=0.0))


def enrolled_rule(log_odds: np.ndarray, recording: np.ndarray) -> tuple[Cusum, float]:
    """The calibrated rule, and the healthy peak it was set from."""
    peak = healthy_peak(log_odds, recording)
    return Cusum(threshold=max(Cusum().threshold, MARGIN * peak), drift=0.0), peak
