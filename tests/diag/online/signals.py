"""A test signal of the online tests: what a streaming detector must cope with, made in code."""

import numpy as np

FS = 16000


def flight_like(seconds, seed=0):
    """Tones, noise and a loudness that changes, so each window's RMS matters."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(seconds * FS)) / FS
    x = sum(0.1 * np.sin(2 * np.pi * f * t + rng.uniform(0, 6)) for f in (80, 160, 320, 1170))
    x = x * (1 + 0.5 * np.sin(2 * np.pi * 0.3 * t)) + 0.02 * rng.standard_normal(len(t))
    return (x / np.abs(x).max() * 0.8).astype(np.float32)
