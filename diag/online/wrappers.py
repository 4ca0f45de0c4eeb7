"""Wrappers for PropFault-v0: spectrogram frames of the newest hop instead of raw audio."""

from __future__ import annotations

import gymnasium
import numpy as np
import torch
from gymnasium import spaces

from propsim.io.errors import UserError

POWER_FLOOR = 1e-10  # added before the log, so silence maps to -100 dB, not -inf


class SpectrogramObservation(gymnasium.ObservationWrapper):
    """Log-power (dB) STFT frames of the newest hop, shape (frames_per_hop, bins), float32.

    Frames run continuously across hops: the last ``n_fft - frame_hop`` samples of the previous
    hop are kept, so frame k of a hop ending at ``t_s`` ends at
    ``t_s - hop_s + (k + 1) * frame_hop / sample_rate``, and the newest frame ends at ``t_s``.
    Before take-off the history is silence. Bins are 0 Hz up to ``max_hz`` (all by default).
    The periodic Hann window and ``torch.stft`` follow the features convention of
    docs/ARCHITECTURE.md.
    """

    def __init__(self, env: gymnasium.Env, n_fft: int = 512, frame_hop: int = 160,
                 max_hz: float | None = None):
        super().__init__(env)
        hop = int(env.observation_space.shape[0])
        if not 0 < frame_hop <= n_fft:
            raise UserError(f"frame_hop: must lie in [1, n_fft={n_fft}], got {frame_hop}")
        if hop % frame_hop:
            raise UserError(f"frame_hop: {frame_hop} samples must divide the env's hop of "
                            f"{hop} samples, so every hop holds whole frames")
        fs = env.unwrapped.sample_rate
        self.n_fft, self.frame_hop = int(n_fft), int(frame_hop)
        self.bins = n_fft // 2 + 1 if max_hz is None else int(np.floor(max_hz * n_fft / fs)) + 1
        if not 1 <= self.bins <= n_fft // 2 + 1:
            raise UserError(f"max_hz: must lie in [0, {fs / 2}] Hz, got {max_hz}")
        self.frequencies_hz = np.arange(self.bins) * fs / n_fft
        self._window = torch.hann_window(n_fft, dtype=torch.float64)
        self._history = np.zeros(n_fft - frame_hop, np.float64)
        # |X| <= sum(window) for samples in [-1, 1]: a finite, honest Box
        top = 10 * np.log10(float(self._window.sum()) ** 2 + POWER_FLOOR)
        self.observation_space = spaces.Box(np.float32(10 * np.log10(POWER_FLOOR)),
                                            np.float32(top), (hop // frame_hop, self.bins),
                                            np.float32)

    def reset(self, **kwargs):
        self._history = np.zeros_like(self._history)  # a new flight starts from silence
        return super().reset(**kwargs)

    def observation(self, observation: np.ndarray) -> np.ndarray:
        x = np.concatenate([self._history, observation.astype(np.float64)])
        self._history = x[len(x) - len(self._history):].copy()
        spec = torch.stft(torch.from_numpy(x), self.n_fft, hop_length=self.frame_hop,
                          window=self._window, center=False, return_complex=True)
        power = spec[: self.bins].abs().square().T.numpy()  # (frames, bins)
        db = 10 * np.log10(power + POWER_FLOOR)
        return np.clip(db, self.observation_space.low,
                       self.observation_space.high).astype(np.float32)
