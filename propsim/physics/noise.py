"""Random processes for synthesis: coloured noise and shaft-speed wander. All take a Generator."""

from __future__ import annotations

import numpy as np
from scipy import signal

# Paul Kellet's economy pink filter: -3 dB/octave within 0.5 dB from 10 Hz to fs/2 (at 44.1 kHz;
# close enough at 16 kHz for background noise).
_PINK_B = np.array([0.049922035, -0.095993537, 0.050612699, -0.004408786])
_PINK_A = np.array([1.0, -2.494956002, 2.017265875, -0.522189400])


def coloured_noise(rng: np.random.Generator, n: int, colour: str, fs: float) -> np.ndarray:
    """Unit-RMS noise whose power falls as 1/f^0 (white), 1/f (pink) or 1/f^2 (brown)."""
    white = rng.standard_normal(n)
    if colour == "white":
        out = white
    elif colour == "pink":
        out = signal.lfilter(_PINK_B, _PINK_A, white)
    elif colour == "brown":
        out = lowpass_one_pole(white, 20.0, fs)
    else:
        raise ValueError(f"unknown noise colour {colour!r}")
    return out / (np.sqrt(np.mean(out**2)) + 1e-12)


def lowpass_one_pole(x: np.ndarray, corner_hz: float, fs: float) -> np.ndarray:
    """First-order low-pass: flat below the corner, power falling as 1/f^2 above it."""
    a = np.exp(-2 * np.pi * corner_hz / fs)
    return signal.lfilter(np.array([1 - a], x.dtype), np.array([1, -a], x.dtype), x)


def fast_broadband(rng: np.random.Generator, n: int, corner_hz: float, fs: float) -> np.ndarray:
    """Low-passed float32 noise from uniform draws (3x cheaper than normal ones); the filter
    sums many draws per output sample, so the result is Gaussian for all practical purposes."""
    uniform = rng.random(n, dtype=np.float32)
    uniform -= np.float32(0.5)
    return lowpass_one_pole(uniform, corner_hz, fs)


def ornstein_uhlenbeck(rng: np.random.Generator, n: int, dt: float, tau: float,
                       sigma: float) -> np.ndarray:
    """A stationary mean-reverting walk with time constant ``tau`` and standard deviation sigma."""
    a = np.exp(-dt / tau)
    drive = rng.standard_normal(n) * sigma * np.sqrt(1 - a * a)
    drive[0] = rng.standard_normal() * sigma  # start in the stationary distribution
    return signal.lfilter([1.0], [1.0, -a], drive)


def speed_jumps(rng: np.random.Generator, n: int, dt: float, sigma: float,
                interval_s: tuple[float, float] = (0.02, 0.05)) -> np.ndarray:
    """Piecewise-constant jumps every 20 to 50 ms (Heutschi 2020): the ESC's speed corrections."""
    duration = n * dt
    gaps = rng.uniform(*interval_s, size=int(duration / interval_s[0]) + 2)
    edges = np.cumsum(gaps)
    levels = rng.normal(0.0, sigma, size=len(edges) + 1)
    return levels[np.searchsorted(edges, np.arange(n) * dt)]
