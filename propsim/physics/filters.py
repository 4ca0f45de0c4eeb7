"""IIR filtering the renderer does for every clip, written out where scipy's general functions
spend more time setting up than filtering: the recording chain draws new corner frequencies
for every clip, and scipy's designer (``signal.butter``: poles, zeros, then pairing into
sections) costs about a millisecond each time, a fifth of a clip's whole chain; a room
high-passes every impulse response, and ``sosfiltfilt`` solves for the filter's steady state
again on every call.

The designs are exact bilinear-transform designs in second-order sections: ``butterworth_sos``
is scipy's filter to rounding (the sections' order and gain split may differ). ``ZeroPhase``
is scipy's forward-backward filtering bit for bit."""

from __future__ import annotations

import numpy as np
from scipy import signal


def butterworth_sos(order: int, cutoff_hz: float, kind: str, fs: float) -> np.ndarray:
    """An even-order Butterworth low-pass or high-pass as ``order // 2`` second-order sections
    (rows b0 b1 b2 a0 a1 a2, as ``scipy.signal.sosfilt`` takes them), each of unit gain in the
    pass band. The cutoff is pre-warped, so the response is -3 dB exactly there."""
    if order < 2 or order % 2:
        raise ValueError(f"butterworth_sos: order must be even and at least 2, got {order}")
    if kind not in ("lowpass", "highpass"):
        raise ValueError(f"butterworth_sos: kind must be lowpass or highpass, got {kind!r}")
    if not 0 < cutoff_hz < fs / 2:
        raise ValueError(f"butterworth_sos: cutoff {cutoff_hz} Hz must lie in (0, {fs / 2})")
    theta = np.pi * (2 * np.arange(order // 2) + 1) / (2 * order)
    warped = 2 * fs * np.tan(np.pi * cutoff_hz / fs)
    poles = warped * (-np.sin(theta) + 1j * np.cos(theta))  # one of each conjugate pair
    if kind == "highpass":
        poles = warped**2 / poles  # the low-pass to high-pass transform s -> warped^2 / s
    z = (2 * fs + poles) / (2 * fs - poles)  # bilinear transform
    a1, a2 = -2 * z.real, np.abs(z) ** 2
    sign = 1.0 if kind == "lowpass" else -1.0  # zeros at z = -1 (low-pass) or z = 1
    gain = (1 + sign * a1 + a2) / 4  # unit gain at DC (low-pass) or at Nyquist (high-pass)
    return np.stack([gain, 2 * sign * gain, gain, np.ones_like(a1), a1, a2], axis=1)


def peaking_biquad(f0: float, gain_db: float, q: float, fs: float):
    """RBJ audio-EQ-cookbook peaking biquad: (b, a), normalised so a[0] = 1."""
    a_gain = 10 ** (gain_db / 40)
    w0 = 2 * np.pi * f0 / fs
    alpha = np.sin(w0) / (2 * q)
    b = np.array([1 + alpha * a_gain, -2 * np.cos(w0), 1 - alpha * a_gain])
    a = np.array([1 + alpha / a_gain, -2 * np.cos(w0), 1 - alpha / a_gain])
    return b / a[0], a / a[0]


class ZeroPhase:
    """``scipy.signal.sosfiltfilt(sos, x)`` (its default odd padding) bit for bit, for one
    filter applied to many short signals: scipy works out the filter's steady state
    (``sosfilt_zi``, a linear solve) and validates again on every call, which costs more than
    filtering a room's impulse response itself."""

    def __init__(self, sos: np.ndarray):
        self.sos = np.asarray(sos, dtype=np.float64)
        self.state = signal.sosfilt_zi(self.sos)
        taps = 2 * len(self.sos) + 1 - min((self.sos[:, 2] == 0).sum(),
                                           (self.sos[:, 5] == 0).sum())
        self.edge = 3 * taps

    def __call__(self, x: np.ndarray) -> np.ndarray:
        edge = self.edge
        if len(x) <= edge:
            raise ValueError(f"ZeroPhase: a signal of {len(x)} samples is too short to pad "
                             f"({edge} needed)")
        ext = np.concatenate((2 * x[0] - x[edge:0:-1], x, 2 * x[-1] - x[-2:-(edge + 2):-1]))
        y, _ = signal.sosfilt(self.sos, ext, zi=self.state * ext[0])
        y, _ = signal.sosfilt(self.sos, y[::-1], zi=self.state * y[-1])
        return y[::-1][edge:-edge]
