"""streamnet: a model whose work per hop is the frames that just arrived.

Propnet pools over time inside its convolutions, so nothing of one hop's window can be reused
by the next hop's, and every 0.1 s hop judges a whole 1 s window again. Here the time axis is
never pooled: a frame encoder whose convolutions are causal and unpadded ("valid") along time
(full, strided, along frequency) turns every spectrogram frame into one map (channels, bands),
and the head judges a window by two means over time: of the last ``ring_frames`` maps (the
whole window) and of the last ``recent_frames`` of them (a quarter second), each then the mean
and max over bands (propnet's pooling). The short mean is there for a break: with the whole
window's mean alone the head's logit is, to first order, a straight line in the share of the
window that is broken, so the alarm waited for most of the window to be broken (measured in
docs/deployment.md); the quarter second is broken all through a quarter second after the
break. A frame's map depends only on itself and the
``receptive - 1`` frames before it, so a stream keeps

- a ring of the last ``ring_frames`` frame maps, and
- each block's context: the last ``time_kernel - 1`` frames of that block's input,

and per hop encodes only the new frames (``step``). Because the window's convolutions are
unpadded in time, the window's first ``receptive - 1`` frames are context only and every map
pooled over comes from real frames, so ``step`` gives the same logits as ``forward`` on the
window (``window_frames = ring_frames + receptive - 1``), to float rounding.

Each frame is whitened along frequency on its own (minus its running mean over
``whiten_bins`` bins), which also removes any constant added to the frame: the window-wide
normalisation of ``features.spectrogram`` (unit RMS, mean log power removed) shifts every
frame of a window by the same constant, so a frame's map does not depend on which window it
is seen in, which is what lets a stream or a whole flight encode each frame once.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from diag.core.feature_settings import MAX_WINDOW_S, FeatureSettings
from diag.core.stream_shapes import receptive_frames, ring_frames, state_shapes
from propsim.io.errors import UserError

NAME = "streamnet"
RECENT_S = 0.25  # the head's second mean: the last quarter second of the window (module doc)
DEFAULT_TIME_KERNELS = (3, 3, 1, 1, 1)
FRAME_RATE_TOLERANCE = 1e-9  # relative: the frame rate a model file records against its features


class CausalBlock(nn.Module):
    """Convolution (3 bands x ``time_kernel`` frames, unpadded in time, frequency stride 2),
    batch norm, ReLU. ``context``: the frames of its input before the first one it outputs."""

    def __init__(self, c_in: int, c_out: int, time_kernel: int):
        super().__init__()
        self.conv = nn.Conv2d(c_in, c_out, (3, time_kernel), stride=(2, 1), padding=(1, 0),
                              bias=False)
        self.norm = nn.BatchNorm2d(c_out)
        self.context = time_kernel - 1

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return F.relu(self.norm(self.conv(x)))


class StreamNet(nn.Module):
    """Frame encoder causal in time, ring of frame maps, mean/max pooling head (module doc).

    ``window_frames``: the frames of the window it judges (training's crop, the detector's
    window); ``frame_rate_hz``: frames per second of its features, recorded so that a model
    file says its own time base (checked against the features when the file is opened).
    """

    fixed_frames: int

    def __init__(self, n_classes: int = 2, n_freq: int | None = None,
                 window_frames: int | None = None, frame_rate_hz: float | None = None,
                 channels: tuple = (8, 16, 32, 48, 64), time_kernels: tuple = DEFAULT_TIME_KERNELS,
                 whiten_bins: int = 31, dropout: float = 0.2, recent_frames: int = 0):
        super().__init__()
        channels = tuple(int(c) for c in channels)
        time_kernels = tuple(int(k) for k in time_kernels)
        if not isinstance(n_freq, int) or n_freq < 2:
            raise UserError(f"{NAME}: n_freq must be a whole number of frequency rows >= 2, "
                            f"got {n_freq!r}")
        if len(time_kernels) != len(channels) or min(time_kernels, default=0) < 1:
            raise UserError(f"{NAME}: time_kernels needs one kernel >= 1 per block "
                            f"({len(channels)}), got {list(time_kernels)}")
        self.receptive = receptive_frames(time_kernels)
        if (isinstance(window_frames, bool) or not isinstance(window_frames, int)
                or window_frames < self.receptive):
            raise UserError(f"{NAME}: window_frames must be a whole number of frames >= its "
                            f"receptive field of {self.receptive}, got {window_frames!r}")
        ring = ring_frames(window_frames, time_kernels)
        if (isinstance(recent_frames, bool) or not isinstance(recent_frames, int)
                or not 0 <= recent_frames <= ring):
            raise UserError(f"{NAME}: recent_frames must be a whole number of frames from 0 "
                            f"(none) to its ring of {ring}, got {recent_frames!r}")
        self.kwargs = dict(n_classes=n_classes, n_freq=n_freq, window_frames=window_frames,
                           frame_rate_hz=frame_rate_hz, channels=list(channels),
                           time_kernels=list(time_kernels), whiten_bins=whiten_bins,
                           dropout=dropout, recent_frames=recent_frames)
        self.fixed_frames = window_frames
        self.ring_frames, self.recent_frames = ring, recent_frames
        self.whiten_bins = whiten_bins
        self.blocks = nn.ModuleList([CausalBlock(a, b, k) for a, b, k in
                                     zip((1,) + channels, channels, time_kernels)])
        pools = 2 if recent_frames else 1  # a file from before the short mean has none
        self.head = nn.Sequential(nn.Dropout(dropout),
                                  nn.Linear(2 * pools * channels[-1], n_classes))

    # --- the whole window --------------------------------------------------------------

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Logits (batch, classes) of windows (batch, freq, frames): the pool of every frame
        map the window holds whole (its frames from ``receptive - 1`` on)."""
        return self.pool_logits(self.encode(x))

    def embed(self, x: torch.Tensor) -> torch.Tensor:
        """What the head sees of windows (batch, freq, frames), as propnet's ``embed``: so a
        streamnet can be the trunk of an enrolled detector."""
        return self.spectrum_embedding(self.pooled(self.encode(x)))

    def encode(self, x: torch.Tensor) -> torch.Tensor:
        """Frame maps (batch, channels, bands, frames - receptive + 1) of spectrograms (batch,
        freq, frames): map i is that of frame i + receptive - 1, from it and those before."""
        if x.shape[-1] < self.receptive:
            raise UserError(f"{NAME}: needs at least {self.receptive} frames, got {x.shape[-1]}")
        h = self.whiten(x.unsqueeze(1))
        for block in self.blocks:
            h = block(h)
        return h

    def pool_logits(self, maps: torch.Tensor) -> torch.Tensor:
        """Logits of frame maps (batch, channels, bands, frames): the mean over all frames and
        over the last ``recent_frames``, each then the mean and max over bands, then the head."""
        return self.spectrum_logits(self.pooled(maps))

    def pooled(self, maps: torch.Tensor) -> list:
        """The means over time of frame maps: all of them, then the last ``recent_frames``."""
        pooled = [maps.mean(dim=3)]
        if self.recent_frames:
            pooled.append(maps[..., -self.recent_frames:].mean(dim=3))
        return pooled

    def spectrum_logits(self, pooled: list) -> torch.Tensor:
        """The head on means over time (each batch, channels, bands)."""
        return self.head(self.spectrum_embedding(pooled))

    @staticmethod
    def spectrum_embedding(pooled: list) -> torch.Tensor:
        """Means over time (each batch, channels, bands) as the head's input: the mean and max
        over bands of each."""
        parts = [p for spectrum in pooled for p in (spectrum.mean(dim=2), spectrum.amax(dim=2))]
        return torch.cat(parts, dim=1)

    def whiten(self, x: torch.Tensor) -> torch.Tensor:
        """Each frame minus its running mean over ``whiten_bins`` bins (edges: the bins that
        exist): per frame, so it needs no context and removes any constant added to a frame."""
        if self.whiten_bins <= 1:
            return x
        k = self.whiten_bins | 1
        if torch.is_grad_enabled():  # training, and the export's trace: the layer as built
            return x - F.avg_pool2d(x, (k, 1), stride=1, padding=(k // 2, 0),
                                    count_include_pad=False)
        # Inference: the same mean from cumulative sums, O(bins) instead of O(bins * k): the
        # pooling was half of a whole flight's encoding on one core.
        rows, half = x.shape[2], k // 2
        sums = F.pad(x.double().cumsum(dim=2), (0, 0, 1, 0))
        hi = torch.arange(rows).add(half + 1).clamp_max(rows)
        lo = torch.arange(rows).sub(half).clamp_min(0)
        count = (hi - lo).to(sums.dtype).view(1, 1, -1, 1)
        return x - ((sums[:, :, hi] - sums[:, :, lo]) / count).to(x.dtype)

    def window_logits(self, maps: torch.Tensor, first) -> torch.Tensor:
        """Logits of many windows of one stream's frame maps (1, channels, bands, frames):
        window j pools the ``ring_frames`` maps from ``first[j]`` on, as ``forward`` pools
        its window's (the means from cumulative sums in float64, so each is O(1))."""
        sums = F.pad(maps[0].double().cumsum(dim=2), (1, 0))
        first = torch.as_tensor(first, dtype=torch.long)
        end = first + self.ring_frames
        spans = [(first, self.ring_frames)]
        if self.recent_frames:
            spans.append((end - self.recent_frames, self.recent_frames))
        pooled = [((sums[..., end] - sums[..., start]) / n).permute(2, 0, 1).float()
                  for start, n in spans]  # each (windows, channels, bands)
        return self.spectrum_logits(pooled)

    def reset_head(self, n_classes: int) -> None:
        self.head[-1] = nn.Linear(self.head[-1].in_features, n_classes)
        self.kwargs["n_classes"] = n_classes

    # --- the stream ----------------------------------------------------------------------

    def state_shapes(self, batch: int = 1) -> list[tuple[int, ...]]:
        """Shapes of the stream's state: the ring (batch, channels, bands, ring_frames), then
        the context (batch, channels in, rows, time_kernel - 1) of each block that has one."""
        k = self.kwargs
        return state_shapes(k["n_freq"], k["channels"], k["time_kernels"], k["window_frames"],
                            batch)

    def initial_state(self, batch: int = 1) -> tuple[torch.Tensor, ...]:
        """An empty stream's state (zeros): ``step`` gives the window's logits once
        ``window_frames`` frames have gone in."""
        return tuple(torch.zeros(shape) for shape in self.state_shapes(batch))

    def step(self, frames: torch.Tensor, state: tuple) -> tuple[torch.Tensor, tuple]:
        """(logits of the window ending at the newest frame, the new state) after ``frames``
        (batch, freq, new frames >= 1) arrive; only the new frames are encoded."""
        maps, contexts = self.encode_new(frames, state[1:])
        ring = torch.cat([state[0], maps], dim=3)[..., -self.ring_frames:]
        return self.pool_logits(ring), (ring, *contexts)

    def encode_new(self, frames: torch.Tensor, contexts) -> tuple[torch.Tensor, list]:
        """Maps of the new frames (batch, channels, bands, new) and each block's new context."""
        h, given, kept = self.whiten(frames.unsqueeze(1)), iter(contexts), []
        for block in self.blocks:
            if block.context:
                h = torch.cat([next(given), h], dim=3)
                kept.append(h[..., -block.context:])
            h = block(h)
        return h, kept


def window_arguments(settings: FeatureSettings, window_s: float) -> dict:
    """The arguments training gives a new streamnet: its window, its frame rate and its short
    mean's frames (a quarter second, never more than the window's ring)."""
    window = settings.frames_for_seconds(window_s)
    recent = max(1, round(RECENT_S * frame_rate_hz(settings)))
    return {"window_frames": window, "frame_rate_hz": frame_rate_hz(settings),
            "recent_frames": min(recent, ring_frames(window, DEFAULT_TIME_KERNELS))}


def frame_rate_hz(settings: FeatureSettings) -> float:
    return settings.sample_rate / settings.hop


def check_stream_fields(path, name: str, kwargs: dict, settings: FeatureSettings) -> None:
    """A streamnet's window, frame rate and short mean as its file records them, before
    anything is built: whole frames within the longest window, the frame rate its features give,
    a short mean within the ring. A refusal is one line naming the file and the field. Other
    models pass."""
    if name != NAME:
        return
    size, kernels = kwargs.get("window_frames"), kwargs.get("time_kernels", DEFAULT_TIME_KERNELS)
    whole = [k for k in kernels if isinstance(k, int) and not isinstance(k, bool)]
    shortest = receptive_frames(whole)
    longest = settings.frames_for_seconds(MAX_WINDOW_S)
    if isinstance(size, bool) or not isinstance(size, int) or not shortest <= size <= longest:
        raise UserError(f"{path}: model_kwargs.window_frames (the ring's window) must be a whole "
                        f"number of frames from {shortest} (its receptive field) to {longest}, "
                        f"got {size!r}")
    rate, wanted = kwargs.get("frame_rate_hz"), frame_rate_hz(settings)
    if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not (
            math.isfinite(rate) and abs(rate - wanted) <= FRAME_RATE_TOLERANCE * wanted):
        raise UserError(f"{path}: model_kwargs.frame_rate_hz is {rate!r}, but its feature "
                        f"settings give {wanted:g} frames per second")
    recent, ring = kwargs.get("recent_frames", 0), ring_frames(size, whole)
    if isinstance(recent, bool) or not isinstance(recent, int) or not 0 <= recent <= ring:
        raise UserError(f"{path}: model_kwargs.recent_frames (the head's short mean) must be a "
                        f"whole number of frames from 0 to the ring's {ring}, got {recent!r}")


def is_streaming(model) -> bool:
    """A model (torch module, or a loaded model holding one) that can encode frames once."""
    module = getattr(model, "model", model)
    return isinstance(module, StreamNet)
