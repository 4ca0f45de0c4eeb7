"""Audio in and out: any file soundfile reads, mixed to mono, resampled; WAVs written exactly.

Every read failure is a ``propsim.io.errors.UserError`` that names the file, so the command
line turns it into one line on stderr instead of a traceback. ``diag`` and ``propsim.listening.fit``
both read recordings through here.
"""

from __future__ import annotations

import stat
from math import gcd
from pathlib import Path

import numpy as np
import soundfile as sf
from scipy.io import wavfile
from scipy.signal import resample_poly

from propsim.io.errors import UserError
from propsim.io.files import atomic_path


def load_audio(path: str | Path, sample_rate: int, dtype: str = "float32") -> np.ndarray:
    """Samples of ``path`` as mono at ``sample_rate`` Hz."""
    samples, rate = read_audio(path, dtype)
    return resample(samples, rate, sample_rate)


MIN_RATE_HZ = 1000  # below this no rotor tone is even representable
MAX_RATE_HZ = 768_000
SILENT_RMS = 10 ** (-90 / 20)  # below 16-bit dither: nothing was recorded
ABSURD_PEAK = 1e3  # +60 dBFS: no recording chain gives this; a broken file or a wrong scale


def read_audio(path: str | Path, dtype: str = "float32") -> tuple[np.ndarray, int]:
    """Samples as mono at the file's own rate, and that rate."""
    check_regular_file(path)
    try:
        data, rate = sf.read(str(path), dtype=dtype, always_2d=True)
    except (sf.LibsndfileError, RuntimeError, OSError, TypeError) as exc:
        raise UserError(f"{path}: cannot read audio: {_reason(exc)}") from None
    if data.shape[0] == 0:
        raise UserError(f"{path}: audio file is empty (no samples)")
    if not np.isfinite(data).all():
        raise UserError(f"{path}: audio holds NaN or infinite samples")
    if not MIN_RATE_HZ <= rate <= MAX_RATE_HZ:
        raise UserError(f"{path}: sampled at {rate} Hz; audio must be sampled at "
                        f"{MIN_RATE_HZ} to {MAX_RATE_HZ} Hz")
    # Channels are microphones at nearly the same place; their mean keeps every rotor audible.
    return np.ascontiguousarray(data.mean(axis=1), dtype=dtype), int(rate)


def check_regular_file(path: str | Path) -> None:
    """A FIFO, a device or a folder is never read as audio: it may never end."""
    try:
        mode = Path(path).stat().st_mode
    except OSError as exc:
        raise UserError(f"{path}: cannot read audio: {exc.strerror or exc}") from None
    if not stat.S_ISREG(mode):
        kind = "a folder" if stat.S_ISDIR(mode) else "not a regular file (a pipe or a device)"
        raise UserError(f"{path}: cannot read audio: {kind}")


def check_level(samples: np.ndarray, path) -> None:
    """Refuse audio no model can judge: silence, or levels no recording chain gives."""
    if len(samples) == 0:
        return
    rms = float(np.sqrt(np.mean(np.square(samples, dtype=np.float64))))
    check_rms_peak(rms, float(np.max(np.abs(samples))), path)


def check_rms_peak(rms: float, peak: float, path) -> None:
    """``check_level`` from a whole file's RMS and peak (what ``scan_audio`` measures)."""
    if rms < SILENT_RMS:
        level = "digital silence" if rms == 0 else f"RMS {20 * np.log10(rms):.0f} dBFS"
        raise UserError(f"{path}: silent or nearly ({level}, below -90 dBFS); nothing to judge")
    if peak > ABSURD_PEAK:
        raise UserError(f"{path}: peak {peak:.3g} is over +60 dBFS; not a recording's level "
                        f"(a broken file or samples in the wrong scale)")


def resample(samples: np.ndarray, rate: int, target: int) -> np.ndarray:
    """Polyphase resampling (anti-aliased) from ``rate`` to ``target`` Hz, dtype kept."""
    if rate == target:
        return samples
    step = gcd(int(rate), int(target))
    out = resample_poly(samples.astype(np.float64), target // step, rate // step)
    return out.astype(samples.dtype)


def write_wav(path: Path, samples: np.ndarray, sample_rate: int) -> None:
    """Mono float32 WAV (IEEE float, what soundfile calls subtype FLOAT), written to a temporary
    name and renamed into place. scipy rather than libsndfile writes it, because libsndfile adds
    a PEAK chunk with a timestamp, and the same samples must give the same bytes."""
    with atomic_path(path) as tmp:
        wavfile.write(tmp, int(sample_rate), np.asarray(samples, dtype=np.float32))


def _reason(exc: Exception) -> str:
    text = str(exc).strip() or type(exc).__name__
    return text.splitlines()[0]
