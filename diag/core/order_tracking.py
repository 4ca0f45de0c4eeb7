"""Computed order tracking: a clip resampled to constant blade-pass angle, so that every shaft
order sits on one spectrogram bin whatever the rotor's speed.

The blade-pass frequency is heard as ``diag rpm`` hears it (``propsim.listening.rpm.track_rpm``: 1 s
frames every 0.5 s, the whole clip if shorter), drawn linearly between frame centres and
integrated into the blade-pass phase. The clip is then read at equal steps of that phase, as if
its blade-pass tone stood at ``reference_hz`` throughout: after the usual STFT a row at
frequency f holds blade-pass order f / reference_hz, and shaft order k of a B-blade rotor sits
at k / B of it, for any rpm. Reading at new instants is linear interpolation of the clip
upsampled four times (polyphase, anti-aliased), so the 4 kHz band loses under 0.1 dB; where the
rotor is slower than the reference, the phase steps are wider than the samples, so the clip is
low-passed first to the band that survives.

Fallback: a clip in which no rotor is heard (``propsim.listening.heard``: silence, toneless noise)
has no shaft to follow and is returned as it is, on its time axis. ``diag predict`` and
``diag evaluate`` already say "no rotor heard" beside such files.

numpy and scipy only: the torch features and the numpy features of the ONNX Runtime path call
this same function, so the two agree.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import butter, resample_poly, sosfiltfilt

from propsim.listening.heard import rotor_heard
from propsim.listening.rpm import track_rpm

UPSAMPLE = 4  # linear interpolation at 4x the rate is flat to 0.1 dB up to rate / 4
ANTI_ALIAS = 0.95  # low-pass edge, as a fraction of the band the slowest phase step keeps


def order_resample(samples: np.ndarray, sample_rate: int, reference_hz: float) -> np.ndarray:
    """``samples`` read at constant blade-pass angle, the blade-pass at ``reference_hz``
    (float32); unchanged when no rotor is heard."""
    x = np.asarray(samples, dtype=np.float64)
    if not rotor_heard(x, sample_rate).heard:
        return np.asarray(samples, dtype=np.float32)
    track = track_rpm(x, sample_rate, blades=1)
    rate = sample_rate * UPSAMPLE
    x = _anti_aliased(x, float(track.bpf_hz.min()) / reference_hz)
    up = resample_poly(x, UPSAMPLE, 1)
    bpf = np.interp(np.arange(len(up)) / rate, track.times_s, track.bpf_hz)
    phase = np.concatenate([[0.0], np.cumsum(bpf[:-1])]) / rate  # blade-pass cycles
    wanted = np.arange(int(phase[-1] * sample_rate / reference_hz)) * (reference_hz / sample_rate)
    return np.interp(wanted, phase, up).astype(np.float32)


def _anti_aliased(x: np.ndarray, slowest_ratio: float) -> np.ndarray:
    """Low-passed to what survives phase steps ``1 / slowest_ratio`` samples wide."""
    if slowest_ratio >= 1.0:
        return x
    return sosfiltfilt(butter(8, ANTI_ALIAS * slowest_ratio, output="sos"), x)
