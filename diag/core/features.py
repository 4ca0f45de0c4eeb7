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

from functools import lru_cache
from pathlib import Path

import numpy as np
import torch

from diag.core.admission import admitted_spectrogram
from diag.core.feature_settings import (
    SCALES,
    FeatureSettings,
    band_bins,
    check_rate,
    filterbank_weights,
)
from diag.core.numpy_features import order_tracked
from propsim.io.audio import read_audio

__all__ = ["SCALES", "FeatureSettings", "band_bins", "bin_frequencies", "check_rate",
           "clip_spectrogram", "filterbank", "spectrogram"]


def bin_frequencies(settings: FeatureSettings) -> np.ndarray:
    """Centre frequency in Hz of each spectrogram row."""
    if settings.scale == "linear":
        return band_bins(settings) * (settings.sample_rate / settings.n_fft)
    return filterbank(settings)[1]


def spectrogram(samples, settings: FeatureSettings) -> torch.Tensor:
    """Log-power spectrogram (freq, time), float32, with the clip's mean log power removed."""
    x = torch.as_tensor(order_tracked(np.asarray(samples, dtype=np.float32), settings))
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
    """``clip_spectrogram`` of audio already read from ``path`` (named in errors), admitted as
    every runtime admits audio (``admission.admitted_spectrogram``: level, rate)."""
    return admitted_spectrogram(samples, rate, settings, path, spectrogram)


@lru_cache(maxsize=8)
def filterbank(settings: FeatureSettings) -> tuple[torch.Tensor, np.ndarray]:
    """Triangular bands evenly spaced on the mel or log axis (``filterbank_weights``), as torch."""
    weights, centres = filterbank_weights(settings)
    return torch.as_tensor(weights, dtype=torch.float32), centres


class TorchFrames:
    """Band power of whole STFT frames, and the log spectrogram of a run of them, in torch:
    exactly the operations of ``spectrogram``. The streaming detector's frame ring calls these;
    ``numpy_features.NumpyFrames`` is the numpy twin for the ONNX Runtime path."""

    def __init__(self, settings: FeatureSettings):
        self.settings = settings
        self.window = torch.hann_window(settings.n_fft, periodic=True)
        self.rows = (torch.as_tensor(band_bins(settings)) if settings.scale == "linear"
                     else filterbank(settings)[0])

    def band_power(self, samples: np.ndarray) -> torch.Tensor:
        """(bins, frames) power of every whole frame of ``samples`` (no centre padding)."""
        s = self.settings
        stft = torch.stft(torch.from_numpy(samples), s.n_fft, s.hop, window=self.window,
                          center=False, return_complex=True)
        power = stft.real.square() + stft.imag.square()
        return power[self.rows] if s.scale == "linear" else self.rows @ power

    @staticmethod
    def stack(frames) -> torch.Tensor:
        return torch.stack(list(frames), dim=1)

    def log_power(self, power: torch.Tensor) -> torch.Tensor:
        """log10(power + eps) with the mean removed: the model's input."""
        logp = torch.log10(power + self.settings.eps)
        return logp - logp.mean()
