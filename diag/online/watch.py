"""``diag watch``: one recording streamed through the detector, hop by hop, and its picture.

The trace is what the online detector decided after every hop (P(faulty), the rule's statistic),
so the plot shows why and when the alarm came, not a replay under other settings.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import NamedTuple

import numpy as np

from diag.online.detect import DEFAULT_HOP_S, StreamingDetector
from diag.online.detector_file import check_hop
from diag.online.recording import hop_decisions, watchable
from propsim.io.errors import UserError
from propsim.io.files import write_figure


class Trace(NamedTuple):
    t_s: np.ndarray  # end of each hop, seconds into the file
    p_faulty: np.ndarray  # NaN where the window had not filled or the hop was not judged
    statistic: np.ndarray
    alarm_s: float | None  # end of the first alarming hop


def watch_trace(detector: StreamingDetector, path: str | Path, hop_s: float = DEFAULT_HOP_S,
                progress: bool | None = None, block: int | None = None) -> Trace:
    """Stream the file through a fresh detector; every hop's decision, the first alarm. The
    file is read ``block`` samples at a time (see ``recording.open_recording``). Settings
    calibrated at another hop are refused (``detector_file.check_hop``)."""
    check_hop_s(hop_s)
    check_hop(detector.calibration, hop_s, detector.loaded.path)
    recording, hop = watchable(path, detector, hop_s, block)
    rate = detector.features.sample_rate
    decided = list(hop_decisions(detector, recording, hop, progress))
    ends, ps, stats, alarms = (np.array(column, dtype=float) for column in zip(*decided))
    alarm_s = float(ends[-1]) / rate if alarms[-1] else None
    return Trace(ends / rate, ps, stats, alarm_s)


def check_hop_s(hop_s) -> None:
    """A hop is a finite number of seconds > 0 (its length in samples is checked on the file)."""
    if isinstance(hop_s, bool) or not isinstance(hop_s, (int, float)) or not (
            math.isfinite(hop_s) and hop_s > 0):
        raise UserError(f"hop_s: must be a finite number of seconds > 0, got {hop_s!r}")


def judged_windows(trace: Trace) -> int:
    """How many hops the model judged (the rest: window not yet full, or skipped)."""
    return int(np.count_nonzero(~np.isnan(trace.p_faulty)))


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
    write_figure(fig, path, dpi=120)
    plt.close(fig)
    return path
