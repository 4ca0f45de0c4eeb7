"""Welch's power spectrum (hann window, half overlap, each segment's mean removed, density
scaling, one-sided), as ``scipy.signal.welch`` makes it, at a tenth of its cost.

scipy transforms its segments one Python call at a time; for a minute of audio that was a third
of ``diag watch``'s CPU time on a streaming model. Here the segments are strided views of the
samples, ``CHUNK`` of them per FFT call, summed on the same grid: the same numbers to float
rounding (relative 1e-12, tests/propsim/test_welch.py). The sums add across spans of a long
file, so a file read in blocks gives the spectrum of the whole.
"""

from __future__ import annotations

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from scipy.fft import rfft
from scipy.signal import get_window

CHUNK = 64  # segments per FFT call: 1 MB of float64 at 16 kHz, in cache


def segment_power(x: np.ndarray, nperseg: int) -> tuple[np.ndarray, int]:
    """(sum over Welch's segments of ``x`` of |rfft(hann * (segment - its mean))|^2, how many)."""
    step = nperseg - nperseg // 2
    window = get_window("hann", nperseg)
    segments = sliding_window_view(np.asarray(x, np.float64), nperseg)[::step]
    total = np.zeros(nperseg // 2 + 1)
    for start in range(0, len(segments), CHUNK):
        chunk = segments[start:start + CHUNK]
        spectrum = rfft((chunk - chunk.mean(axis=1, keepdims=True)) * window, axis=1)
        total += (spectrum.real ** 2 + spectrum.imag ** 2).sum(axis=0)
    return total, len(segments)


def welch_density(mean_power: np.ndarray, nperseg: int, sample_rate: int):
    """(frequencies, scipy.signal.welch's one-sided density) from the segments' mean power."""
    window = get_window("hann", nperseg)
    density = mean_power / (sample_rate * np.sum(window ** 2))
    density[1:-1 if nperseg % 2 == 0 else None] *= 2
    return np.fft.rfftfreq(nperseg, 1 / sample_rate), density
