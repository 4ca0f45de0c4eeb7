"""A whole recording through the streaming detector, fast and in bounded memory.

The file is read in blocks at the model's rate (a file up to ``audio_blocks.LONG_S`` whole,
exactly as ever); ``hop_windows`` makes the windows the detector's ring would make after each
hop, a batch at a time, the model (torch or ONNX Runtime, whichever the detector holds) judges
each batch, and the rule then sees the hops one by one, in order. Each batch is dropped once
the rule has seen it, so memory stays a block and a batch whatever the file's length, and a
long file runs far faster than real time.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path
from typing import NamedTuple

import numpy as np
from tqdm import tqdm

from diag.core.feature_settings import check_rate
from diag.core.verdict import p_faulty
from diag.online.frame_stream import FrameSpan, span_probabilities
from diag.online.hop_windows import hop_batches
from propsim.io import audio_blocks
from propsim.io.audio import check_level, check_rms_peak, read_audio, resample
from propsim.io.audio_blocks import (
    mono_blocks,
    resampled_blocks,
    resampled_length,
    scan_audio,
)
from propsim.io.console import progress_disabled
from propsim.io.errors import UserError
from propsim.listening.heard import Heard, rotor_heard, rotor_heard_in_blocks


class Recording(NamedTuple):
    path: str
    n_samples: int  # at the model's rate
    blocks: Callable[[], Iterator[np.ndarray]]  # a fresh pass over the samples at that rate
    heard: Heard


def recording_samples(path: str | Path, detector) -> np.ndarray:
    """The file at the model's rate, refused when the model cannot judge it."""
    samples, rate = read_audio(path)
    check_rate(rate, detector.features, path)
    check_level(samples, path)
    return resample(samples, rate, detector.features.sample_rate)


def open_recording(path: str | Path, detector, block: int | None = None) -> Recording:
    """The recording, checked as ``recording_samples`` checks it. Up to ``LONG_S`` and with no
    ``block`` given it is read whole; otherwise it is read ``block`` samples at a time (default
    ``audio_blocks.BLOCK``), every pass, and whether a rotor is heard is measured in blocks too."""
    if block is None and not _long(path):
        samples = recording_samples(path, detector)
        rate = detector.features.sample_rate
        return Recording(str(path), len(samples), lambda: iter([samples]),
                         rotor_heard(samples, rate))
    block = block or audio_blocks.BLOCK
    info = scan_audio(path, block)
    check_rms_peak(info.rms, info.peak, path)
    check_rate(info.rate, detector.features, path)
    target = detector.features.sample_rate
    n_samples = resampled_length(info.frames, info.rate, target)
    rotor = rotor_heard_in_blocks(mono_blocks(path, block), info.rate)
    return Recording(str(path), n_samples, lambda: resampled_blocks(path, info, target, block),
                     rotor)


def _long(path) -> bool:
    try:
        rate, frames = audio_blocks.file_info(path)
    except UserError:
        return False  # read_audio says why
    return frames > audio_blocks.LONG_S * rate


def watchable(path: str | Path, detector, hop_s: float,
              block: int | None = None) -> tuple[Recording, int]:
    """(the recording, hop in samples) of a file the detector can judge, refused with one line
    otherwise: wrong rate or level, shorter than the window, a hop longer than the file or the
    window, or no rotor heard at all. ``block``: see ``open_recording``."""
    recording = open_recording(path, detector, block)
    n, rate = recording.n_samples, detector.features.sample_rate
    if n < detector.window_samples:
        raise UserError(f"{path}: {n / rate:.2f} s of audio, shorter than the "
                        f"detector's window of {detector.window_s:.2f} s, so it is never judged")
    hop = hop_samples(hop_s, n, rate, path)
    if hop > detector.window_samples:
        raise UserError(f"hop_s: {hop_s} s is longer than the detector's window of "
                        f"{detector.window_s:.3f} s: audio would be dropped unseen")
    if not recording.heard.heard:
        raise UserError(f"{path}: no rotor heard, so nothing to watch: {recording.heard.reason}")
    return recording, hop


def first_alarm_in(detector, recording: Recording, hop: int, progress=None) -> int | None:
    """The sample index at the end of the first alarming hop, or None; the detector is reset
    before and after."""
    for end, _, _, alarm in hop_decisions(detector, recording, hop, progress):
        if alarm:
            return end
    return None


def hop_decisions(detector, recording: Recording, hop: int, progress=None):
    """(end sample, P(faulty), statistic, alarm) after every hop, as the online detector decides
    them, up to and including the first alarm. P is NaN on hops the detector does not judge
    (window not yet full, or skipped by every_n_hops), whose statistic carries over. The model
    judges batches of windows; the rule then sees them one by one, in order."""
    detector.reset()
    statistic = 0.0
    bar = tqdm(total=recording.n_samples // hop, unit="hop", desc="diag watch",
               disable=progress_disabled(progress))
    try:
        for batch in hop_batches(detector, recording.blocks(), hop):
            ps = iter(_p_faulty(detector, batch.windows))
            for end, judged in zip(batch.ends.tolist(), batch.judged.tolist()):
                p, alarm = float("nan"), False
                if judged:
                    p = next(ps)
                    statistic, alarm = detector.rule.update(p)
                yield end, p, statistic, alarm
                if alarm:
                    return  # the alarm: nothing after it is decided
            bar.update(len(batch.ends))
    finally:
        bar.close()
        detector.reset()


def _p_faulty(detector, windows) -> list[float]:
    if windows is None:
        return []
    if isinstance(windows, FrameSpan):  # a streaming model: each frame encoded once
        return p_faulty(span_probabilities(detector.loaded, windows),
                        detector.loaded.classes).tolist()
    return p_faulty(detector.loaded.window_probabilities(windows), detector.loaded.classes).tolist()


def hop_samples(hop_s: float, n_samples: int, rate: int, path) -> int:
    hop = int(round(hop_s * rate))
    if hop < 1:
        raise UserError(f"hop_s: must be at least one sample long, got {hop_s}")
    if hop > n_samples:
        raise UserError(f"hop_s: {hop_s} s is longer than {path} ({n_samples / rate:.3f} s), "
                        f"so nothing would be judged")
    return hop
