"""Shaft-order lines at a fine resolution, each read as its prominence over the spectrum around it.

Why: at the spectrogram's n_fft of 2048 and 16 kHz a bin is 7.8 Hz wide, so the lines of
rotors running a few per cent apart (2 to 4 Hz apart at 110 Hz) share one bin, and a change of
one rotor's line drowns in its neighbours'. One window's own FFT, zero-padded to half a hertz,
keeps them apart. A line's level over the median of the spectrum within a quarter shaft order
of it (its prominence, in dB) does not move with what colours a whole band: the room, the
microphone, the recording chain, a broadband background. The prominences are read on a fine
grid of shaft orders of the heard blade-pass tone and max-pooled over a few steps, so that
rotors a few per cent apart, and a thrust change between flights, land on the same cells.

``diag run enrol`` compares this feature, judged against a drone's own enrolled levels, with
the enrolled detector's embedding (diag/experiments/enrol/methods.py).
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import maximum_filter1d, median_filter

from propsim.listening.rpm import estimate_bpf

ORDER_STEP = 0.02  # of the shaft rate: 1 Hz at a 50 Hz shaft
POOL_STEPS = 5  # cells a line may move between flights and still meet itself
FLOOR_ORDERS = 0.25  # the neighbourhood whose median is a line's floor
PAD = 2  # zero-padding factor of the FFT: half-hertz bins on a 1 s window
HIGHEST_ORDER_OVER_BLADES = 2  # up to twice the blade-pass tone


def order_grid(blades: int) -> np.ndarray:
    return np.arange(0.5, HIGHEST_ORDER_OVER_BLADES * blades + 0.5, ORDER_STEP)


def line_prominence(samples: np.ndarray, fs: int, blades: int) -> np.ndarray:
    """Prominence in dB (``order_grid(blades)`` cells) of the window's lines at every fine
    shaft order of its heard blade-pass tone."""
    x = np.asarray(samples, dtype=np.float64)
    shaft = estimate_bpf(x, fs) / blades
    size = PAD * len(x)
    freqs = np.fft.rfftfreq(size, 1.0 / fs)
    keep = freqs <= (HIGHEST_ORDER_OVER_BLADES * blades + 1) * shaft
    power = np.abs(np.fft.rfft(x * np.hanning(len(x)), size)[keep]) ** 2
    db = 10 * np.log10(power + 1e-20)
    floor_bins = int(round(FLOOR_ORDERS * shaft / freqs[1])) | 1  # odd: centred on the bin
    prominence = db - median_filter(db, size=floor_bins, mode="nearest")
    grid = np.interp(order_grid(blades) * shaft, freqs[keep], prominence)
    return maximum_filter1d(grid, POOL_STEPS)

