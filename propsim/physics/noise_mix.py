"""Real noise at render time: the noise step a recipe drew (which file, where in it, at what
SNR), added to a clip. Drawing that step from a bank of files is propsim.datasets.noise_bank's
job; here the step is only applied, so a mixed clip re-renders from its recipe alone, given the
same noise folder.

Files of the shared real data are stored in a recipe as ``realdata`` and their path inside it,
resolved against $PROPDIAG_REALDATA, else ``../shared/realdata`` (from the working folder, then
from the repository), so a recipe does not depend on where the data sits.
"""

from __future__ import annotations

import os
from functools import lru_cache
from pathlib import Path

import numpy as np

from propsim.io.array_cache import ArrayCache
from propsim.io.audio import MAX_RATE_HZ, MIN_RATE_HZ, read_audio, resample
from propsim.io.audio_blocks import BLOCK, _ratio, file_info, mono_blocks, resampled_length
from propsim.io.errors import UserError
from propsim.physics.distractor import add as add_distractor

REALDATA_VARIABLE = "PROPDIAG_REALDATA"
REALDATA = "realdata"  # the bank name a recipe stores for files of the shared real data
SYNTHETIC = "synthetic"
# Per process: at 16 kHz ESC-50 folds 1 to 3 and the whole soundscape (about 210 MB) fit, so a
# generation run reads each file once per worker; one file longer than that is kept alone.
NOISE_CACHE_BYTES = 256 * 2**20
# A file longer than this at the clip's rate (float64 bytes: 4 Mi samples, 262 s at 16 kHz) is
# never held: each clip reads only its excerpt, with the resampling filter's margin, so a
# worker's memory is bounded by the clip, not by an hour-long recording. Files up to it are read
# whole and cached, exactly as before (the same samples, so the same datasets).
LONG_NOISE_BYTES = NOISE_CACHE_BYTES // 8


def realdata_root() -> Path | None:
    """The shared real data folder, or None when it is not on this machine."""
    chosen = os.environ.get(REALDATA_VARIABLE)
    candidates = [Path(chosen)] if chosen else [
        Path.cwd().parent / "shared" / "realdata",
        Path(__file__).resolve().parents[2].parent / "shared" / "realdata"]
    for folder in candidates:
        if (folder / "esc50").is_dir() or (folder / "soundscapes").is_dir():
            return folder.resolve()
    return None



def mix_noise(mix: np.ndarray, step: dict, fs: int) -> np.ndarray:
    """``mix`` with the step's noise added at its SNR re ``mix``'s RMS (float64 out)."""
    if step["bank"] == SYNTHETIC:
        # The distractor's level is re the clip; the step's SNR is the drone re the noise.
        drawn = {**step["distractor"], "level_db": -step["snr_db"]}
        return add_distractor(mix, fs, drawn).astype(np.float64)
    noise = noise_excerpt(step, len(mix), fs)
    scale = rms(mix) / rms(noise) * 10 ** (-step["snr_db"] / 20)
    return mix + noise * scale


def noise_excerpt(step: dict, length: int, fs: int) -> np.ndarray:
    """``length`` samples of the step's file from its offset, looped when the file is shorter
    (a read-only view of the cached file when it is not); a long file is read around them."""
    path = _resolve(step)
    total = _long_length(path, fs)
    if total:
        return _long_excerpt(path, fs, total, int(round(step["offset_s"] * fs)) % total, length)
    samples = _noise_file(path, fs)
    start = int(round(step["offset_s"] * fs)) % len(samples)
    if start + length <= len(samples):
        return samples[start:start + length]
    return np.take(samples, np.arange(start, start + length), mode="wrap")  # the file, looped


_NOISE_FILES = ArrayCache(NOISE_CACHE_BYTES)


def _noise_file(path: str, fs: int) -> np.ndarray:
    """A noise file at ``fs``, its mean removed (a recorder's DC offset is not noise); read once
    per process while it fits the cache (a bank draws a file per clip)."""
    return _NOISE_FILES((path, fs), lambda: _read_noise_file(path, fs))


def _read_noise_file(path: str, fs: int) -> np.ndarray:
    samples, rate = read_audio(path, "float64")
    samples = resample(samples, rate, fs)
    return samples - samples.mean()


def _long_length(path: str, fs: int) -> int:
    """The file's length at ``fs`` when it is too long to hold (``LONG_NOISE_BYTES``), else 0."""
    rate, frames = file_info(path)  # the header alone
    if not MIN_RATE_HZ <= rate <= MAX_RATE_HZ:
        return 0  # read_audio's refusal, in its words
    total = resampled_length(frames, rate, fs)
    return total if total * 8 > LONG_NOISE_BYTES else 0


def _long_excerpt(path: str, fs: int, total: int, start: int, length: int) -> np.ndarray:
    """Samples ``[start, start + length)`` of the long file at ``fs``, its mean removed,
    looped past its end, read piece by piece (never the whole file)."""
    mean = _file_mean(path)
    pieces, left = [], length
    while left > 0:
        take = min(left, total - start)
        pieces.append(_span_at(path, fs, start, start + take) - mean)
        left -= take
        start = 0
    return np.concatenate(pieces) if pieces else np.zeros(0)


def _span_at(path: str, fs: int, first: int, last: int) -> np.ndarray:
    """Samples ``[first, last)`` of the file at ``fs`` (float64), as resampling the whole file
    gives them: the input read on a multiple of the decimation factor, with a margin wider than
    the filter on each side, resampled, then cut."""
    rate, frames = file_info(path)
    if rate == fs:
        return _read_span(path, first, last)
    up, down, margin = _ratio(rate, fs)
    begin = first * down // up // down * down
    lo = max(0, begin - margin)
    hi = min(frames, -(-last * down // up) + margin)
    y = resample(_read_span(path, lo, hi), rate, fs)
    skip = lo * up // down
    return y[first - skip:last - skip]


def _read_span(path: str, start: int, stop: int) -> np.ndarray:
    blocks = [_finite(b, path) for b in mono_blocks(path, BLOCK, start, stop, "float64")]
    return np.concatenate([np.zeros(0), *blocks])


@lru_cache(maxsize=64)
def _file_mean(path: str) -> float:
    """The mean of the whole file at its own rate (a recorder's DC offset), one block at a time."""
    total, count = 0.0, 0
    for block in mono_blocks(path, BLOCK, dtype="float64"):
        total += float(_finite(block, path).sum())
        count += len(block)
    if count == 0:
        raise UserError(f"{path}: audio file is empty (no samples)")
    return total / count


def _finite(block: np.ndarray, path) -> np.ndarray:
    if not np.isfinite(block).all():
        raise UserError(f"{path}: audio holds NaN or infinite samples")
    return block


def _resolve(step: dict) -> str:
    if step["bank"] != REALDATA:
        return str(Path(step["bank"]) / step["file"])
    root = realdata_root()
    if root is None:
        raise UserError(f"noise: the recipe mixes {step['file']} of the shared real data, which "
                        f"is not here (../shared/realdata or ${REALDATA_VARIABLE})")
    return str(root / step["file"])


def rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) + 1e-12
