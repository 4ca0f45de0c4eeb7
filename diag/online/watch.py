"""``diag watch``: one recording streamed through the detector, hop by hop, and its picture.

The trace is what the online detector decided after every hop (P(faulty), the rule's statistic),
so the plot shows why and when the alarm came, not a replay under other settings.
"""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import numpy as np

from diag.online.detect import DEFAULT_HOP_S, StreamingDetector
from propsim.heard import rotor_heard
from propsim.io.audio import load_audio
from propsim.io.errors import UserError


class Trace(NamedTuple):
    t_s: np.ndarray  # end of each hop, seconds into the file
    p_faulty: np.ndarray  # NaN where the window had not filled or the hop was not judged
    statistic: np.ndarray
    alarm_s: float | None  # end of the first alarming hop


def watch_trace(detector: StreamingDetector, path: str | Path,
                hop_s: float = DEFAULT_HOP_S) -> Trace:
    """Stream the file through a fresh detector; every hop's decision, the first alarm."""
    samples = load_audio(path, detector.features.sample_rate)
    rate = detector.features.sample_rate
    heard = rotor_heard(samples, rate)
    if not heard.heard:
        raise UserError(f"{path}: no rotor heard, so nothing to watch: {heard.reason}")
    if len(samples) < detector.window_samples:
        raise UserError(f"{path}: {len(samples) / rate:.2f} s of audio, shorter than the "
                        f"detector's window of {detector.window_s:.2f} s, so it is never judged")
    hop = int(round(hop_s * rate))
    if hop < 1:
        raise UserError(f"hop_s: must be at least one sample long, got {hop_s}")
    detector.reset()
    ends, ps, stats, alarm_s = [], [], [], None
    judged_before = None
    for end in range(hop, len(samples) + 1, hop):
        decision = detector.update(samples[end - hop:end])
        fresh = decision is not judged_before  # a skipped hop returns the previous decision
        judged_before = decision
        ends.append(end / rate)
        ps.append(decision.p_faulty if fresh else np.nan)
        stats.append(decision.statistic)
        if decision.alarm and alarm_s is None:
            alarm_s = end / rate
            break
    return Trace(np.array(ends), np.array(ps, float), np.array(stats, float), alarm_s)


def plot_trace(trace: Trace, path: Path, title: str, threshold: float, rule: str) -> Path:
    """P(faulty) per hop above, the rule's statistic and its threshold below, the alarm in red."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path.parent.mkdir(parents=True, exist_ok=True)
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    judged = ~np.isnan(trace.p_faulty)
    top.plot(trace.t_s[judged], trace.p_faulty[judged], ".-", ms=3, label="P(faulty) per hop")
    top.set_ylim(-0.02, 1.02)
    top.set_ylabel("P(faulty)")
    bottom.plot(trace.t_s, trace.statistic, color="tab:green", label=f"{rule} statistic")
    bottom.axhline(threshold, color="grey", ls="--", label=f"threshold {threshold:.3g}")
    bottom.set_ylabel("statistic")
    bottom.set_xlabel("time into the recording, s")
    for ax in (top, bottom):
        if trace.alarm_s is not None:
            ax.axvline(trace.alarm_s, color="red", label=f"alarm at {trace.alarm_s:.2f} s")
        ax.legend(loc="upper left", fontsize=8)
    top.set_title(title + ("" if trace.alarm_s is not None else ": no alarm"))
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
