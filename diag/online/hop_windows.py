"""The streaming detector's windows of a recording fed in blocks, made a batch at a time.

``FrameRing`` makes the few new frames of every hop and stacks its window again each time,
which is right for a live stream but costs a file more than the model does. Here the frames
under a whole batch of windows are made in one STFT on the ring's grid (frame j starts at
sample j * frame hop, counted from the file's start), and the window after each hop is a
slice of them, normalised as ``FrameRing.spectrogram`` normalises it: unit RMS of the samples
under the window (from prefix sums of squares), then the mean log power removed. The hops
judged are the ring's too: counted from the first full window, ``every_n_hops`` apart.
Between blocks only the samples from the oldest frame a later window can still need are
kept, so memory is a block whatever the file's length; the windows equal the ring's up to
float rounding (``tests/diag/online/test_hop_windows.py``).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from typing import NamedTuple

import numpy as np

from diag.online.frame_stream import FrameSpan, frame_log_power, frame_mean_squares, streams_frames

BATCH = 32  # windows per forward pass: on one core, 16 to 32 beat 64 and more (cache size)


class HopBatch(NamedTuple):
    ends: np.ndarray  # end sample of each hop, in order
    judged: np.ndarray  # bool per hop: the detector judges its window
    windows: object  # (judged hops, bins, frames) float32, torch or numpy like the ring; or None
    # (a streaming model's: a FrameSpan, the frames under them, each encoded once)


def hop_batches(detector, blocks: Iterable[np.ndarray], hop: int,
                batch: int = BATCH) -> Iterator[HopBatch]:
    """Every whole hop of the joined blocks, in order, with the windows the detector judges;
    each batch holds at most ``batch`` windows."""
    stream = _Stream(detector, hop)
    for block in blocks:
        yield from stream.feed(np.asarray(block, np.float32), batch)


class _Stream:
    """Samples kept from the oldest frame still needed, and where the hops have got to."""

    def __init__(self, detector, hop: int):
        self.s, self.n, self.every = detector.features, detector.n_frames, detector.every_n_hops
        self.maths, self.hop = detector.ring.maths, hop
        self.torch = detector.loaded.backend == "torch"
        self.streaming = streams_frames(detector.loaded)
        self.samples = np.zeros(0, np.float32)
        self.first_frame = 0  # the frame self.samples starts at
        self.hops = 0  # hops already passed on
        self.first_full = None  # number of the first hop whose window was full

    def feed(self, block: np.ndarray, batch: int) -> Iterator[HopBatch]:
        s = self.s
        self.samples = np.concatenate([self.samples, block])
        fed = self.first_frame * s.hop + len(self.samples)
        ends = np.arange(self.hops + 1, fed // self.hop + 1, dtype=np.int64) * self.hop
        if not len(ends):
            return
        frames = np.where(ends < s.n_fft, 0, 1 + (ends - s.n_fft) // s.hop)  # complete per hop
        judged = self._judged(np.arange(self.hops + 1, self.hops + 1 + len(ends)), frames)
        self.hops += len(ends)
        cut = np.flatnonzero(judged)[batch::batch]  # the hops where a new batch begins
        for e, j, f in zip(np.split(ends, cut), np.split(judged, cut), np.split(frames, cut)):
            yield HopBatch(e, j, self._windows(f[j] - self.n) if j.any() else None)
        self._forget(int(frames[-1]) - self.n)

    def _judged(self, numbers: np.ndarray, frames: np.ndarray) -> np.ndarray:
        full = frames >= self.n  # once full, the ring stays full
        if self.first_full is None and full.any():
            self.first_full = int(numbers[np.argmax(full)])
        if self.first_full is None:
            return full
        return full & ((numbers - self.first_full) % self.every == 0)

    def _windows(self, first: np.ndarray):
        """(windows, bins, frames) of the windows starting at frames ``first``."""
        s, n = self.s, self.n
        lo, hi = int(first[0]), int(first[-1]) + n  # frames of this batch's windows
        at = (lo - self.first_frame) * s.hop  # where frame lo starts in self.samples
        x = self.samples[at:at + s.n_fft + (hi - lo - 1) * s.hop]
        power = self.maths.band_power(x)  # (bins, hi - lo), as the ring makes them
        energy = np.concatenate([[0.0], np.cumsum(np.square(x, dtype=np.float64))])
        if self.streaming:
            mean_squares = frame_mean_squares(energy, hi - lo, s.n_fft, s.hop)
            return FrameSpan(frame_log_power(power, mean_squares, s.eps), first - lo)
        span = s.n_fft + (n - 1) * s.hop  # samples under one window
        start = (first - lo) * s.hop
        mean_square = np.maximum((energy[start + span] - energy[start]) / span, 1e-24)
        columns = (first - lo)[:, None] + np.arange(n)
        if self.torch:
            return _torch_windows(power, columns, mean_square, s.eps)
        return _numpy_windows(power, columns, mean_square, s.eps)

    def _forget(self, oldest: int) -> None:
        """Drop the samples before frame ``oldest``: every later window starts there or after."""
        drop = max(0, oldest - self.first_frame)
        self.samples = self.samples[drop * self.s.hop:]
        self.first_frame += drop


def _torch_windows(power, columns: np.ndarray, mean_square: np.ndarray, eps: float):
    import torch

    scale = torch.as_tensor(mean_square, dtype=torch.float32)[:, None, None]
    windows = power[:, torch.as_tensor(columns)].permute(1, 0, 2) / scale
    logp = torch.log10(windows + eps)
    return (logp - logp.mean(dim=(1, 2), keepdim=True)).contiguous()


def _numpy_windows(power: np.ndarray, columns: np.ndarray, mean_square: np.ndarray,
                   eps: float) -> np.ndarray:
    scale = mean_square.astype(np.float32)[:, None, None]
    windows = power[:, columns].transpose(1, 0, 2) / scale
    logp = np.log10(windows + np.float32(eps))
    return np.ascontiguousarray(logp - logp.mean(axis=(1, 2), keepdims=True))
