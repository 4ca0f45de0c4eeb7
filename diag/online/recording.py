"""A whole recording through the streaming detector, fast and in bounded memory.

The frames are made hop by hop by the detector's own ring, exactly as online; only the model
(torch or ONNX Runtime, whichever the detector holds) runs on batches of windows, and each
batch is dropped once the rule has seen it, so memory stays a batch whatever the file's
length, and a long file runs far faster than real time.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from tqdm import tqdm

from diag.core.feature_settings import check_rate
from diag.core.verdict import p_faulty
from propsim.io.audio import check_level, read_audio, resample
from propsim.io.console import progress_disabled
from propsim.io.errors import UserError

BATCH = 64


def recording_samples(path: str | Path, detector) -> np.ndarray:
    """The file at the model's rate, refused when the model cannot judge it."""
    samples, rate = read_audio(path)
    check_rate(rate, detector.features, path)
    check_level(samples, path)
    return resample(samples, rate, detector.features.sample_rate)


def first_alarm_in(detector, samples: np.ndarray, hop: int, progress=None) -> int | None:
    """The sample index at the end of the first alarming hop, or None; the detector is reset
    before and after."""
    detector.reset()
    windows, ends = [], []
    hops = range(hop, len(samples) + 1, hop)
    try:
        for end in tqdm(hops, unit="hop", desc="diag watch",
                        disable=progress_disabled(progress)):
            detector.ring.push(samples[end - hop:end])
            if detector._judges_now():
                windows.append(detector.ring.spectrogram())
                ends.append(end)
            if len(windows) == BATCH:
                alarm = _judge(detector, windows, ends)
                if alarm is not None:
                    return alarm
                windows, ends = [], []
        return _judge(detector, windows, ends) if windows else None
    finally:
        detector.reset()


def _judge(detector, windows, ends) -> int | None:
    probs = detector.loaded.window_probabilities(windows)
    for p, end in zip(p_faulty(probs, detector.loaded.classes).tolist(), ends):
        if detector.rule.update(float(p))[1]:
            return end
    return None


def hop_samples(hop_s: float, n_samples: int, rate: int, path) -> int:
    hop = int(round(hop_s * rate))
    if hop < 1:
        raise UserError(f"hop_s: must be at least one sample long, got {hop_s}")
    if hop > n_samples:
        raise UserError(f"hop_s: {hop_s} s is longer than {path} ({n_samples / rate:.3f} s), "
                        f"so nothing would be judged")
    return hop
