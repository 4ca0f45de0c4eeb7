"""The spectrogram of ``diag/core/features.py`` in numpy alone, for the ONNX Runtime path.

An exported model (``diag export``) starts at the spectrogram, so a drone's companion computer
needs this half and no torch. It matches ``features.spectrogram`` up to float rounding (numpy's
FFT and torch's round differently); ``tests/diag/core/test_numpy_features.py`` holds
it to that.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.fft import rfft

from diag.core.admission import admitted_spectrogram
from diag.core.feature_settings import FeatureSettings, band_bins, filterbank_weights
from diag.core.order_tracking import order_resample
from propsim.io.audio import read_audio
from propsim.io.errors import UserError


class NumpyFrames:
    """Band power of whole STFT frames, and the log spectrogram of a run of them, in numpy.

    The streaming detector's frame ring calls these; ``features.TorchFrames`` is its torch twin.
    """

    def __init__(self, settings: FeatureSettings):
        self.settings = settings
        n = np.arange(settings.n_fft)
        self.window = (0.5 - 0.5 * np.cos(2 * np.pi * n / settings.n_fft)).astype(np.float32)
        self.linear = settings.scale == "linear"
        if self.linear:  # the band is a run of whole bins: a slice, so no copy of the rest
            bins = band_bins(settings)
            self.rows = slice(int(bins[0]), int(bins[-1]) + 1)
        else:
            self.rows = filterbank_weights(settings)[0]

    def band_power(self, samples: np.ndarray) -> np.ndarray:
        """(bins, frames) float32 power of every whole frame of ``samples`` (no centre padding)."""
        s = self.settings
        frames = np.lib.stride_tricks.sliding_window_view(samples, s.n_fft)[::s.hop]
        # scipy's FFT: the same pocketfft, about 8x numpy's on these float32 frames (one core)
        spectrum = rfft(frames * self.window, axis=1)
        if self.linear:  # the power of the band's bins only
            spectrum = spectrum[:, self.rows]
        power = (spectrum.real ** 2 + spectrum.imag ** 2).T
        # C order, as before: the mean of log_power sums in memory order, so the bits stay put
        return np.ascontiguousarray((power if self.linear else self.rows @ power), np.float32)

    @staticmethod
    def stack(frames) -> np.ndarray:
        # The frames as rows, then transposed: cheaper than stacking 1-D columns one by one
        # (the streaming ring's window, every hop); C order, so log_power's mean sums as before.
        return np.ascontiguousarray(np.array(frames).T)

    def log_power(self, power: np.ndarray) -> np.ndarray:
        """log10(power + eps) with the mean removed: the model's input."""
        logp = np.log10(power + np.float32(self.settings.eps))
        return logp - logp.mean()


def spectrogram(samples, settings: FeatureSettings) -> np.ndarray:
    """``features.spectrogram`` in numpy: (freq, time) float32, mean log power removed."""
    x = order_tracked(np.asarray(samples, dtype=np.float32), settings)
    # Unit RMS first, as in torch, so eps sits at the same depth below every clip.
    x = x / max(float(np.sqrt(np.mean(np.square(x, dtype=np.float64)))), 1e-12)
    frames = NumpyFrames(settings)
    return frames.log_power(frames.band_power(x.astype(np.float32)))


def order_tracked(x: np.ndarray, settings: FeatureSettings) -> np.ndarray:
    """Mono float32 samples checked for length, read at constant blade-pass angle when the
    settings ask for order tracking; torch's ``features.spectrogram`` starts here too."""
    if x.ndim != 1:
        raise UserError(f"spectrogram: expected mono samples, got shape {x.shape}")
    if len(x) < settings.n_fft:
        raise UserError(f"clip is {len(x)} samples ({len(x) / settings.sample_rate:.3f} s), "
                        f"shorter than one analysis window of {settings.n_fft} samples "
                        f"({settings.n_fft / settings.sample_rate:.3f} s)")
    if not settings.order_bpf_hz:
        return x
    tracked = order_resample(x, settings.sample_rate, settings.order_bpf_hz)
    if len(tracked) < settings.n_fft:
        raise UserError(f"clip of {len(x) / settings.sample_rate:.3f} s holds too few blade "
                        f"passes for one analysis window at order_bpf_hz "
                        f"{settings.order_bpf_hz:g}; a longer clip is needed")
    return tracked


def clip_spectrogram(path: str | Path, settings: FeatureSettings) -> np.ndarray:
    """Read, mix down, resample and transform one file, admitted as every runtime admits audio
    (``admission.admitted_spectrogram``: level, rate); errors name the file."""
    samples, rate = read_audio(path)
    return admitted_spectrogram(samples, rate, settings, path, spectrogram)
