"""The shaft-order imbalance metric per hop: what a vibration engineer's detector watches.

Equal blades cancel every shaft order that is not a multiple of the blade count B (their
loads repeat every 1/B of a turn), so a healthy rotor sounds at the blade-pass frequency
B f1 and its harmonics only. A broken blade brings back the once-per-turn line f1 and the other
orders (docs/ARCHITECTURE.md, "A broken blade"). The metric is the energy at the orders that a
healthy rotor cancels, relative to the energy at the blade-pass harmonics, in dB, over the
detector's 1 s window after every hop. The shaft rate comes from the audio itself
(``propsim.listening.rpm.track_rpm`` with ``causal=True``: the blade-pass frequency of each window,
held for a second, searched near the tone of the mean spectrum heard so far, so no value reads audio
after its own window).

It feeds the field baselines of ``diag/online/field_baselines.py``: PX4's imbalanced-propeller
check (a low-passed vibration metric against a threshold), CUSUM and Page-Hinkley.
"""

from __future__ import annotations

import numpy as np

from propsim.listening.rpm import track_rpm

WINDOW_S = 1.0
TRACK_EVERY = 10  # hops between shaft-rate estimates (1 s, the cost of the metric): held between
CHUNK = 32  # windows per FFT batch: bounds memory on long flights


def cancelled_orders(blades: int) -> np.ndarray:
    """Shaft orders up to the fourth blade-pass harmonic that a healthy rotor cancels."""
    orders = np.arange(1, 4 * blades + 2)
    return orders[orders % blades != 0]


def imbalance_per_hop(samples: np.ndarray, fs: int, blades: int, hop: int) -> np.ndarray:
    """The metric (dB) after each whole hop, NaN until a whole window has been heard."""
    size = int(round(WINDOW_S * fs))
    n_hops = len(samples) // hop
    out = np.full(n_hops, np.nan)
    if len(samples) < size:
        return out
    x = np.asarray(samples, np.float64)
    # Window k covers samples [k hop, k hop + size); it closes hop (k hop + size) / hop - 1.
    starts = np.arange(0, len(x) - size + 1, hop)
    hops = (starts + size) // hop - 1
    keep = ((starts + size) % hop == 0) & (hops < n_hops)
    # The shaft rate of the newest window tracked so far (causal: never a later window).
    track = track_rpm(x, fs, blades, frame_s=WINDOW_S, hop_s=TRACK_EVERY * hop / fs,
                      causal=True)
    shaft = np.asarray(track.bpf_hz)[np.arange(len(starts)) // TRACK_EVERY] / blades
    n_fft = 1 << int(np.ceil(np.log2(size)))
    freqs = np.fft.rfftfreq(n_fft, 1 / fs)
    taper = np.hanning(size)
    odd, even = cancelled_orders(blades), np.arange(1, 5) * blades
    bins = _bins_needed(freqs, shaft, max(odd.max(), even.max()))
    windows = np.lib.stride_tricks.sliding_window_view(x, size)  # a view: no index arrays
    for lo in range(0, len(starts), CHUNK):
        rows = np.flatnonzero(keep[lo:lo + CHUNK]) + lo
        if not len(rows):
            continue
        frames = windows[starts[rows]]  # copies of the rows, as an index array would gather
        frames = frames - frames.mean(axis=1, keepdims=True)
        power = np.abs(np.fft.rfft(frames * taper, n_fft, axis=1)[:, :bins]) ** 2
        cum = np.concatenate([np.zeros((len(rows), 1)), np.cumsum(power, axis=1)], axis=1)
        out[hops[rows]] = (_band_db(cum, freqs[:bins], shaft[rows], odd)
                           - _band_db(cum, freqs[:bins], shaft[rows], even))
    return out


def _bins_needed(freqs: np.ndarray, shaft: np.ndarray, top_order: int) -> int:
    """How many low bins hold every band the metric sums: the bands end at a quarter order
    above the top order, far below the Nyquist bin, and the spectrum above them is never read
    (the band edges found in the shorter spectrum are the same)."""
    top = np.max(shaft) * (top_order + 0.25) if len(shaft) else np.inf
    if not np.isfinite(top):
        return len(freqs)
    return min(len(freqs), int(np.searchsorted(freqs, top, side="right")) + 1)


def _band_db(cum: np.ndarray, freqs: np.ndarray, shaft: np.ndarray, orders) -> np.ndarray:
    """dB of the summed energy within +/- 1/4 order of each order, per window."""
    centres = shaft[:, None] * np.asarray(orders)[None, :]
    half = 0.25 * shaft[:, None]
    lo = np.searchsorted(freqs, centres - half)
    hi = np.maximum(np.searchsorted(freqs, centres + half), lo + 1).clip(max=len(freqs))
    rows = np.arange(len(shaft))[:, None]
    energy = (cum[rows, hi] - cum[rows, lo]).sum(axis=1)
    return 10 * np.log10(energy + 1e-20)
