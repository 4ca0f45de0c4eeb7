"""A whole recording through the streaming detector, fast and in bounded memory.

The file is checked in one pass of blocks (rate, NaN, level), then read again block by block
at the model's rate (``propsim.io.audio_blocks``) and cut into hops. The frames are made hop by
hop by the detector's own ring, exactly as online; only the model runs on batches of windows,
and each batch is dropped once the rule has seen it, so memory stays a block and a batch
whatever the file's length, and a long file runs far faster than real time.
"""

from __future__ import annotations

from collections.abc import Iterator
from math import ceil
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from diag.core.features import check_rate
from diag.core.model_file import p_faulty
from propsim.io.audio import check_rms_peak
from propsim.io.audio_blocks import resampled_blocks, scan_audio
from propsim.io.console import progress_disabled
from propsim.io.errors import UserError

BATCH = 64


def alarm_in_file(detector, path: str | Path, hop_s: float, progress=None) -> float | None:
    """Seconds into the file at which the alarm would have sounded, or None; refused when the
    model cannot judge the file."""
    info = scan_audio(path)
    check_rate(info.rate, detector.features, path)
    check_rms_peak(info.rms, info.peak, path)
    rate = detector.features.sample_rate
    n_samples = ceil(info.frames * rate / info.rate)  # its length at the model's rate
    if n_samples < detector.window_samples:
        raise UserError(f"{path}: {n_samples / rate:.3f} s of audio, "
                        f"shorter than the detector's window of {detector.window_s:.3f} s, so "
                        f"it is never judged")
    hop = hop_samples(hop_s, n_samples, rate, path)
    if hop > detector.window_samples:
        raise UserError(f"hop_s: {hop_s} s is longer than the detector's window of "
                        f"{detector.window_s:.3f} s: audio would be dropped unseen")
    hops = hops_of(resampled_blocks(path, info, rate), hop)
    end = first_alarm_in(detector, hops, n_samples // hop, progress)
    return None if end is None else end * hop / rate


def hops_of(blocks: Iterator[np.ndarray], hop: int) -> Iterator[np.ndarray]:
    """Consecutive whole hops of the joined blocks (a last partial hop is never heard)."""
    buf = np.zeros(0, np.float32)
    for block in blocks:
        buf = np.concatenate([buf, block]) if len(buf) else block
        whole = len(buf) // hop
        for i in range(whole):
            yield buf[i * hop:(i + 1) * hop]
        buf = buf[whole * hop:]


@torch.inference_mode()
def first_alarm_in(detector, hops: Iterator[np.ndarray], total: int,
                   progress=None) -> int | None:
    """How many hops were heard when the first alarm sounded, or None; the detector is reset
    before and after."""
    detector.reset()
    windows, ends = [], []
    try:
        for n, samples in enumerate(tqdm(hops, total=total, unit="hop", desc="diag watch",
                                         disable=progress_disabled(progress)), start=1):
            detector.ring.push(samples)
            if detector._judges_now():
                windows.append(detector.ring.spectrogram())
                ends.append(n)
            if len(windows) == BATCH:
                alarm = _judge(detector, windows, ends)
                if alarm is not None:
                    return alarm
                windows, ends = [], []
        return _judge(detector, windows, ends) if windows else None
    finally:
        detector.reset()


def _judge(detector, windows, ends) -> int | None:
    probs = detector.model(torch.stack(windows)).softmax(dim=1)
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
