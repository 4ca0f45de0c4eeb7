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
from propsim.heard import rotor_heard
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


def watchable(path: str | Path, detector, hop_s: float) -> tuple[np.ndarray, int]:
    """(samples at the model's rate, hop in samples) of a recording the detector can judge,
    refused with one line otherwise: wrong rate or level, shorter than the window, a hop longer
    than the file or the window, or no rotor heard at all."""
    samples = recording_samples(path, detector)
    rate = detector.features.sample_rate
    if len(samples) < detector.window_samples:
        raise UserError(f"{path}: {len(samples) / rate:.2f} s of audio, shorter than the "
                        f"detector's window of {detector.window_s:.2f} s, so it is never judged")
    hop = hop_samples(hop_s, len(samples), rate, path)
    if hop > detector.window_samples:
        raise UserError(f"hop_s: {hop_s} s is longer than the detector's window of "
                        f"{detector.window_s:.3f} s: audio would be dropped unseen")
    heard = rotor_heard(samples, rate)
    if not heard.heard:
        raise UserError(f"{path}: no rotor heard, so nothing to watch: {heard.reason}")
    return samples, hop


def first_alarm_in(detector, samples: np.ndarray, hop: int, progress=None) -> int | None:
    """The sample index at the end of the first alarming hop, or None; the detector is reset
    before and after."""
    for end, _, _, alarm in hop_decisions(detector, samples, hop, progress):
        if alarm:
            return end
    return None


def hop_decisions(detector, samples: np.ndarray, hop: int, progress=None):
    """(end sample, P(faulty), statistic, alarm) after every hop, as the online detector decides
    them, up to and including the first alarm. P is NaN on hops the detector does not judge
    (window not yet full, or skipped by every_n_hops), whose statistic carries over. The model
    judges batches of windows; the rule then sees them one by one, in order."""
    detector.reset()
    batch, statistic = [], 0.0  # batch: (end, window or None) not yet decided
    try:
        for end in tqdm(range(hop, len(samples) + 1, hop), unit="hop", desc="diag watch",
                        disable=progress_disabled(progress)):
            detector.ring.push(samples[end - hop:end])
            batch.append((end, detector.ring.spectrogram() if detector._judges_now() else None))
            if end + hop > len(samples) or sum(w is not None for _, w in batch) == BATCH:
                decided = _decide(detector, batch, statistic)
                yield from decided
                if decided and decided[-1][3]:
                    return  # the alarm: nothing after it is decided
                statistic, batch = (decided[-1][2] if decided else statistic), []
    finally:
        detector.reset()


def _decide(detector, batch: list, statistic: float) -> list:
    """The decisions of a batch of hops, up to the first alarm in it."""
    windows = [w for _, w in batch if w is not None]
    ps = iter(p_faulty(detector.loaded.window_probabilities(windows),
                       detector.loaded.classes).tolist() if windows else [])
    decided = []
    for end, window in batch:
        p, alarm = float("nan"), False
        if window is not None:
            p = next(ps)
            statistic, alarm = detector.rule.update(p)
        decided.append((end, p, statistic, alarm))
        if alarm:
            break
    return decided


def hop_samples(hop_s: float, n_samples: int, rate: int, path) -> int:
    hop = int(round(hop_s * rate))
    if hop < 1:
        raise UserError(f"hop_s: must be at least one sample long, got {hop_s}")
    if hop > n_samples:
        raise UserError(f"hop_s: {hop_s} s is longer than {path} ({n_samples / rate:.3f} s), "
                        f"so nothing would be judged")
    return hop
