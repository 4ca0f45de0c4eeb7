"""The feature settings, with no torch: what a model file or an ONNX file says its
spectrograms are, checked on construction, and the FFT bins and bands they select.

``diag/core/features.py`` (torch) and ``diag/core/numpy_features.py`` (numpy, for the ONNX
Runtime path on a drone) both make spectrograms from these settings.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from functools import lru_cache

import numpy as np

from propsim.io.errors import UserError

MAX_WINDOW_S = 60.0  # the longest window one judgement hears (and the longest hop)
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
    # 0: the plain spectrogram. Above 0: computed order tracking (order_tracking.py), the clip
    # read at constant blade-pass angle as if its blade-pass tone stood at this many Hz, so a
    # row at f Hz holds blade-pass order f / order_bpf_hz whatever the rpm.
    order_bpf_hz: float = 0.0

    def __post_init__(self):
        problem = self._problem()
        if problem:
            raise UserError(f"feature settings: {problem}")

    def _problem(self):
        if not 1000 <= self.sample_rate <= 768_000:
            return f"sample_rate must lie in 1000 to 768000 Hz, got {self.sample_rate}"
        if not self.n_fft <= 65536 or not self.n_mels <= 4096:
            return f"n_fft at most 65536 and n_mels at most 4096, got {self.n_fft}, {self.n_mels}"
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
        if self.order_bpf_hz and not 20 <= self.order_bpf_hz <= self.sample_rate / 8:
            return (f"order_bpf_hz must be 0 (no order tracking) or lie in 20 to "
                    f"sample_rate / 8 = {self.sample_rate / 8:g} Hz, got {self.order_bpf_hz}")
        if len(band_bins(self)) < 2:
            return "the band holds fewer than two FFT bins; widen it or raise n_fft"
        return None

    def to_dict(self) -> dict:
        # Without order tracking the dict is what it was before the option existed, so model
        # files, ONNX metadata and every key derived from them keep their bytes.
        data = asdict(self)
        if not self.order_bpf_hz:
            del data["order_bpf_hz"]
        return data

    @classmethod
    def from_dict(cls, data: dict) -> FeatureSettings:
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise UserError(f"feature settings: unknown key(s) {', '.join(unknown)}")
        for f in fields(cls):
            value = data.get(f.name, f.default)
            kind = {"int": int, "float": (int, float), "str": str}[str(f.type)]
            if isinstance(value, bool) or not isinstance(value, kind) or (
                    isinstance(value, float) and not math.isfinite(value)):
                raise UserError(f"feature settings: {f.name} must be a finite {f.type}, "
                                f"got {value!r}")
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


@lru_cache(maxsize=8)
def filterbank_weights(settings: FeatureSettings) -> tuple[np.ndarray, np.ndarray]:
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
    return weights, edges[1:-1]


def _warps(scale: str):
    if scale == "mel":
        return (lambda f: 2595.0 * np.log10(1.0 + np.asarray(f) / 700.0),
                lambda m: 700.0 * (10.0 ** (np.asarray(m) / 2595.0) - 1.0))
    return np.log, np.exp


def check_features(model_features: FeatureSettings, data_features: FeatureSettings,
                   where="model") -> None:
    """Features must be made exactly as the model was trained on them."""
    ours, theirs = asdict(model_features), asdict(data_features)
    differ = [f"{k} {ours[k]} (model) vs {theirs[k]}" for k in ours if ours[k] != theirs[k]]
    if differ:
        raise UserError(f"{where}: feature settings do not match the model's: {'; '.join(differ)}")


def check_rate(rate: int, settings: FeatureSettings, path) -> None:
    """A file must hold the whole band the model's features read."""
    if rate / 2 < settings.fmax_hz:
        raise UserError(f"{path}: sampled at {rate} Hz, so it holds nothing above {rate / 2:g} Hz, "
                        f"but the model's features reach {settings.fmax_hz:g} Hz")
