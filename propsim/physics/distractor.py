"""Sounds that are not the drone: a label-preserving augmentation for real clips.

Real recordings carry other sounds (voices, birds, engines, wind: the DroneAudioDataset's
``mixed_`` clips are drones mixed with such noise). A detector that has heard only the drone
takes any new tone for a broken blade. Adding sounds that follow no shaft order, to healthy
and faulty clips alike, teaches it that they say nothing about the propellers.

Two kinds, each drawn into a plain dict (``draw_distractor``) and applied purely (``add``):

- a harmonic complex at a random pitch with vibrato and an on/off envelope (voices, birds,
  engines, sirens): its partials are multiples of its own f0, not of the shaft rate;
- a burst of band-limited coloured noise (wind, traffic, rustle).
"""

from __future__ import annotations

import numpy as np
from scipy.signal import butter, sosfilt

from propsim.physics.noise import coloured_noise

LEVEL_DB = (-20.0, 0.0)  # distractor RMS re the clip's RMS
PITCH_HZ = (80.0, 1500.0)
COLOURS = ("white", "pink", "brown")


def draw_distractor(rng: np.random.Generator, duration_s: float) -> dict:
    kind = "harmonic" if rng.uniform() < 0.6 else "noise"
    start = float(rng.uniform(0.0, 0.5 * duration_s))
    common = {"kind": kind, "level_db": float(rng.uniform(*LEVEL_DB)),
              "start_s": start, "stop_s": float(rng.uniform(start + 0.25 * duration_s,
                                                            duration_s)),
              "seed": int(rng.integers(2**63))}
    if kind == "harmonic":
        return {**common, "f0_hz": float(np.exp(rng.uniform(*np.log(PITCH_HZ)))),
                "partials": int(rng.integers(1, 11)), "rolloff_db": float(rng.uniform(1, 12)),
                "vibrato_pct": float(rng.uniform(0.0, 3.0)),
                "vibrato_hz": float(rng.uniform(0.5, 6.0))}
    low = float(np.exp(rng.uniform(np.log(50.0), np.log(3000.0))))
    return {**common, "colour": COLOURS[int(rng.integers(len(COLOURS)))],
            "band_hz": [low, float(min(low * rng.uniform(1.5, 8.0), 7500.0))]}


def add(samples: np.ndarray, fs: int, distractor: dict) -> np.ndarray:
    """``samples`` with the distractor added at its level re their RMS; float32."""
    x = np.asarray(samples, dtype=np.float64)
    rng = np.random.default_rng(distractor["seed"])
    sound = (_harmonic(len(x), fs, distractor, rng) if distractor["kind"] == "harmonic"
             else _noise(len(x), fs, distractor, rng))
    times = np.arange(len(x)) / fs
    envelope = np.clip(np.minimum(times - distractor["start_s"],
                                  distractor["stop_s"] - times) / 0.02, 0.0, 1.0)
    sound *= envelope
    rms = lambda s: float(np.sqrt(np.mean(np.square(s)))) + 1e-12  # noqa: E731
    scale = rms(x) / rms(sound[envelope > 0] if (envelope > 0).any() else sound)
    out = x + sound * scale * 10 ** (distractor["level_db"] / 20)
    return np.clip(out, -1.0, 1.0).astype(np.float32)


def _harmonic(n: int, fs: int, d: dict, rng) -> np.ndarray:
    times = np.arange(n) / fs
    f0 = d["f0_hz"] * (1 + d["vibrato_pct"] / 100 * np.sin(2 * np.pi * d["vibrato_hz"] * times
                                                          + rng.uniform(0, 2 * np.pi)))
    phase = 2 * np.pi * np.cumsum(f0) / fs
    out = np.zeros(n)
    for k in range(1, d["partials"] + 1):
        if k * d["f0_hz"] * 1.05 < 0.45 * fs:
            out += 10 ** (-d["rolloff_db"] * (k - 1) / 20) * np.sin(k * phase
                                                                     + rng.uniform(0, 2 * np.pi))
    return out


def _noise(n: int, fs: int, d: dict, rng) -> np.ndarray:
    low, high = d["band_hz"]
    sos = butter(4, [low, min(high, 0.49 * fs)], btype="bandpass", fs=fs, output="sos")
    return sosfilt(sos, coloured_noise(rng, n, d["colour"], fs))
