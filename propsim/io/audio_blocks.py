"""Long recordings in blocks: memory bounded by the block, whatever the file's length.

``scan_audio`` checks a whole file (rate, NaN, level) in one pass of blocks, so nothing is
judged of a file that would be refused; ``resampled_blocks`` then yields it at another rate
block by block. Each input block is read with a margin wider than the resampling filter's half
length and starts on a multiple of the decimation factor, so the blocks join into exactly
(up to float rounding) what ``audio.resample`` gives for the whole file.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from math import ceil, gcd

import numpy as np
import soundfile as sf

from propsim.io.audio import MAX_RATE_HZ, MIN_RATE_HZ, _reason, check_regular_file, resample
from propsim.io.errors import UserError

BLOCK = 1 << 20  # samples per block: ~65 s at 16 kHz, tens of MB with every copy made of it
LONG_S = 60.0  # files up to this long are still read whole (today's exact path)


@dataclass(frozen=True)
class AudioInfo:
    path: str
    rate: int
    frames: int
    rms: float
    peak: float

    @property
    def seconds(self) -> float:
        return self.frames / self.rate


def _open(path) -> sf.SoundFile:
    check_regular_file(path)
    try:
        return sf.SoundFile(str(path))
    except (sf.LibsndfileError, RuntimeError, OSError, TypeError) as exc:
        raise UserError(f"{path}: cannot read audio: {_reason(exc)}") from None


def file_info(path) -> tuple[int, int]:
    """The file's rate and length in samples, from its header alone."""
    with _open(path) as f:
        return int(f.samplerate), int(f.frames)


def mono_blocks(path, block: int, start: int = 0, stop: int | None = None,
                dtype: str = "float32") -> Iterator[np.ndarray]:
    """Mono samples of ``path`` from ``start`` to ``stop`` at its own rate, ``block`` at a time."""
    with _open(path) as f:
        try:
            f.seek(start)
            left = (f.frames if stop is None else min(stop, f.frames)) - start
            while left > 0:
                data = f.read(min(block, left), dtype=dtype, always_2d=True)
                if len(data) == 0:
                    return
                left -= len(data)
                # As read_audio: the channels' mean keeps every rotor audible.
                yield np.ascontiguousarray(data.mean(axis=1), dtype=dtype)
        except (sf.LibsndfileError, RuntimeError, OSError) as exc:
            raise UserError(f"{path}: cannot read audio: {_reason(exc)}") from None


def readable_info(path) -> tuple[int, int]:
    """(rate, frames) of a file read_audio would take: not empty, at a rate it accepts."""
    rate, frames = file_info(path)
    if frames == 0:
        raise UserError(f"{path}: audio file is empty (no samples)")
    if not MIN_RATE_HZ <= rate <= MAX_RATE_HZ:
        raise UserError(f"{path}: sampled at {rate} Hz; audio must be sampled at "
                        f"{MIN_RATE_HZ} to {MAX_RATE_HZ} Hz")
    return rate, frames


def read_audio_start(path, seconds: float, dtype: str = "float32") -> tuple[np.ndarray, int]:
    """``audio.read_audio`` of the file's first ``seconds`` only (all of a shorter file), with
    its refusals (empty, NaN, rate): what needs only the start of a recording never holds the
    rest of an hour-long one."""
    rate, frames = readable_info(path)
    stop = min(frames, ceil(seconds * rate))
    samples = _joined(mono_blocks(path, BLOCK, 0, stop, dtype)).astype(dtype, copy=False)
    if len(samples) == 0:
        raise UserError(f"{path}: audio file is empty (no samples)")
    if not np.isfinite(samples).all():
        raise UserError(f"{path}: audio holds NaN or infinite samples")
    return samples, rate


def scan_audio(path, block: int | None = None) -> AudioInfo:
    """One pass over the file: read_audio's refusals (empty, NaN, rate) and its RMS and peak."""
    rate, frames = readable_info(path)
    energy, peak, count = 0.0, 0.0, 0
    for x in mono_blocks(path, block or BLOCK):
        if not np.isfinite(x).all():
            raise UserError(f"{path}: audio holds NaN or infinite samples")
        energy += float(np.square(x, dtype=np.float64).sum())
        peak = max(peak, float(np.max(np.abs(x))))
        count += len(x)
    if count == 0:
        raise UserError(f"{path}: audio file is empty (no samples)")
    return AudioInfo(str(path), rate, count, float(np.sqrt(energy / count)), peak)


def _ratio(rate: int, target: int) -> tuple[int, int, int]:
    """(up, down, margin): resample_poly's factors, and the input samples read beyond each
    side of a block (a multiple of ``down``) so the block joins exactly."""
    step = gcd(rate, target)
    up, down = target // step, rate // step
    # resample_poly's filter reaches 10 * max(up, down) upsampled samples each side.
    return up, down, ceil((10 * max(up, down) / up + 2) / down) * down


def resampled_length(frames: int, rate: int, target: int) -> int:
    """Samples of a file of ``frames`` at ``rate`` once resampled to ``target`` whole."""
    up, down, _ = _ratio(rate, target)
    return -(-frames * up // down)


def resampled_excerpt(path, target: int, first: int, last: int) -> np.ndarray:
    """Samples ``[first, last)`` of the file at ``target`` Hz, as the whole file resampled at
    once holds them, read from around that stretch only."""
    rate, frames = file_info(path)
    if rate == target:
        return _joined(mono_blocks(path, BLOCK, first, last))
    up, down, margin = _ratio(rate, target)
    start = first * down // up // down * down  # on a multiple of down, at or before first
    lo = max(0, start - margin)
    hi = min(frames, -(-last * down // up) + margin)
    y = resample(_joined(mono_blocks(path, BLOCK, lo, hi)), rate, target)
    skip = lo * up // down
    return y[first - skip:last - skip]


def _joined(blocks) -> np.ndarray:
    return np.concatenate([np.zeros(0, np.float32), *blocks])


def resampled_blocks(path, info: AudioInfo, target: int,
                     block: int | None = None) -> Iterator[np.ndarray]:
    """Consecutive blocks of the file at ``target`` Hz; joined, they are the whole file
    resampled at once."""
    block = block or BLOCK
    if info.rate == target:
        yield from mono_blocks(path, block)
        return
    up, down, margin = _ratio(info.rate, target)
    block = max(1, block // down) * down
    total = ceil(info.frames * up / down)
    for start in range(0, info.frames, block):
        lo, hi = max(0, start - margin), min(info.frames, start + block + margin)
        x = np.concatenate(list(mono_blocks(path, hi - lo, lo, hi)))
        y = resample(x, info.rate, target)
        skip = (start - lo) * up // down
        first = start * up // down
        yield y[skip:skip + min(block * up // down, total - first)]


def spans(blocks: Iterator[np.ndarray], length: int, step: int) -> Iterator[np.ndarray]:
    """Spans ``[k * step, k * step + length)`` of the joined blocks, then what is left after
    the last whole span (shorter), if it holds samples no span covered."""
    buf = np.zeros(0, np.float32)
    for b in blocks:
        buf = np.concatenate([buf, b])
        while len(buf) >= length:
            yield buf[:length]
            buf = buf[step:]
    if len(buf) > max(0, length - step):
        yield buf
