"""Clips become log-power spectrograms: the paper's Hann-window STFT, cut to the rotor band.

X(t, k) = sum_n w(n) x(n + t h) exp(-2 pi i k n / N) via ``torch.stft`` (Hann window, no
centre padding, so every frame holds real samples), then log10(|X|^2 + eps). The defaults suit
rotor tones: shaft orders of 10 in props sit 70 to 100 Hz apart and the sidebands of a broken
blade sit one shaft order from each blade-pass line, so n_fft = 2048 at 16 kHz (7.8 Hz bins,
128 ms) resolves them while rpm wander (0.5%) still fits in a bin up to ~1.5 kHz.

The settings are a small frozen dataclass that serialises to a plain dict and travels inside
the model file, so a model always sees features made exactly as in training.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from functools import lru_cache
from pathlib import Path

import numpy as np
import torch

from propsim.io.audio import read_audio, resample
from propsim.io.errors import UserError

SCALES = ("linear", "mel", "log")


@dataclass(frozen=True)
class FeatureSettings:
    sample_rate: int = 16000
    n_fft: int = 2048
    hop: int = 512
    fmin_hz: float = 20.0
    fmax_hz: float = 4000.0
    # linear: FFT bins (the paper); mel / log: n_mels triangular bands on that warped axis.
    # On a log axis an rpm change is a shift, which convolution handles for free.
    scale: str = "linear"
    n_mels: int = 128
    eps: float = 1e-10

    def __post_init__(self):
        problem = self._problem()
        if problem:
            raise UserError(f"feature settings: {problem}")

    def _problem(self):
        if self.sample_rate < 1000:
            return f"sample_rate must be at least 1000 Hz, got {self.sample_rate}"
        if self.n_fft < 16 or not 0 < self.hop <= self.n_fft:
            return f"need n_fft >= 16 and 0 < hop <= n_fft, got n_fft {self.n_fft}, hop {self.hop}"
        if not 0 <= self.fmin_hz < self.fmax_hz <= self.sample_rate / 2:
            return (f"need 0 <= fmin_hz < fmax_hz <= sample_rate / 2 = {self.sample_rate / 2}, "
                    f"got {self.fmin_hz} to {self.fmax_hz}")
        if self.scale not in SCALES:
            return f"scale must be one of {', '.join(SCALES)}, got {self.scale!r}"
        if self.scale != "linear" and self.n_mels < 2:
            return f"n_mels must be at least 2, got {self.n_mels}"
        if self.scale == "log" and self.fmin_hz <= 0:
            return "a log scale needs fmin_hz > 0"
        if len(band_bins(self)) < 2:
            return "the band holds fewer than two FFT bins; widen it or raise n_fft"
        return None

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> FeatureSettings:
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise UserError(f"feature settings: unknown key(s) {', '.join(unknown)}")
        return cls(**data)

    @property
    def n_bins(self) -> int:
        """Rows of the spectrogram."""
        return len(band_bins(self)) if self.scale == "linear" else self.n_mels

    def frames(self, n_samples: int) -> int:
        """Spectrogram columns for a clip of ``n_samples`` (0 if shorter than one window)."""
        return 0 if n_samples < self.n_fft else 1 + (n_samples - self.n_fft) // self.hop

    def frames_for_seconds(self, seconds: float) -> int:
        return self.frames(int(round(seconds * self.sample_rate)))


def band_bins(settings: FeatureSettings) -> np.ndarray:
    """Indices of the FFT bins inside [fmin_hz, fmax_hz]."""
    df = settings.sample_rate / settings.n_fft
    lo = math.ceil(settings.fmin_hz / df - 1e-9)
    hi = math.floor(settings.fmax_hz / df + 1e-9)
    return np.arange(lo, hi + 1)


def bin_frequencies(settings: FeatureSettings) -> np.ndarray:
    """Centre frequency in Hz of each spectrogram row."""
    if settings.scale == "linear":
        return band_bins(settings) * (settings.sample_rate / settings.n_fft)
    return filterbank(settings)[1]


def spectrogram(samples, settings: FeatureSettings) -> torch.Tensor:
    """Log-power spectrogram (freq, time), float32, with the clip's mean log power removed."""
    x = torch.as_tensor(np.asarray(samples, dtype=np.float32))
    if x.ndim != 1:
        raise UserError(f"spectrogram: expected mono samples, got shape {tuple(x.shape)}")
    if x.numel() < settings.n_fft:
        raise UserError(f"clip is {x.numel()} samples ({x.numel() / settings.sample_rate:.3f} s), "
                        f"shorter than one analysis window of {settings.n_fft} samples "
                        f"({settings.n_fft / settings.sample_rate:.3f} s)")
    # Unit RMS first, so eps sits at the same depth below every clip whatever its gain.
    x = x / x.square().mean().sqrt().clamp_min(1e-12)
    window = torch.hann_window(settings.n_fft, periodic=True)
    stft = torch.stft(x, settings.n_fft, settings.hop, window=window, center=False,
                      return_complex=True)
    power = stft.real.square() + stft.imag.square()
    if settings.scale == "linear":
        power = power[torch.as_tensor(band_bins(settings))]
    else:
        power = filterbank(settings)[0] @ power
    logp = torch.log10(power + settings.eps)
    # Per-clip normalisation: the recording gain (and mic sensitivity) becomes irrelevant.
    return (logp - logp.mean()).contiguous()


def clip_spectrogram(path: str | Path, settings: FeatureSettings) -> torch.Tensor:
    """Read, mix down, resample and transform one file; errors name the file."""
    samples, rate = read_audio(path)
    return samples_spectrogram(samples, rate, settings, path)


def samples_spectrogram(samples: np.ndarray, rate: int, settings: FeatureSettings,
                        path: str | Path) -> torch.Tensor:
    """``clip_spectrogram`` of audio already read from ``path`` (named in errors)."""
    if rate / 2 < settings.fmax_hz:
        raise UserError(f"{path}: sampled at {rate} Hz, so it holds nothing above {rate / 2:g} Hz, "
                        f"but the model's features reach {settings.fmax_hz:g} Hz")
    try:
        return spectrogram(resample(samples, rate, settings.sample_rate), settings)
    except UserError as exc:
        raise UserError(f"{path}: {exc}") from None


@lru_cache(maxsize=8)
def filterbank(settings: FeatureSettings) -> tuple[torch.Tensor, np.ndarray]:
    """Triangular bands evenly spaced on the mel or log axis; each row averages its bins."""
    warp, unwarp = _warps(settings.scale)
    edges = unwarp(np.linspace(warp(settings.fmin_hz), warp(settings.fmax_hz),
                               settings.n_mels + 2))
    freqs = np.arange(settings.n_fft // 2 + 1) * (settings.sample_rate / settings.n_fft)
    lower, centre, upper = edges[:-2, None], edges[1:-1, None], edges[2:, None]
    rising = (freqs - lower) / (centre - lower)
    falling = (upper - freqs) / (upper - centre)
    weights = np.clip(np.minimum(rising, falling), 0.0, None)
    # Low bands can be narrower than one FFT bin: give them their nearest bin, never nothing.
    empty = weights.sum(axis=1) == 0
    weights[empty, np.abs(freqs[None, :] - centre[empty]).argmin(axis=1)] = 1.0
    weights /= weights.sum(axis=1, keepdims=True)
    return torch.as_tensor(weights, dtype=torch.float32), edges[1:-1]


def _warps(scale: str):
    if scale == "mel":
        return (lambda f: 2595.0 * np.log10(1.0 + np.asarray(f) / 700.0),
                lambda m: 700.0 * (10.0 ** (np.asarray(m) / 2595.0) - 1.0))
    return np.log, np.exp
