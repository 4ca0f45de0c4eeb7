"""Training's augmentation of spectrograms: random time crops, each stretched in frequency as
another rpm would stretch it."""

from __future__ import annotations

import math

import torch


def augment(specs: list, frames: int, freqs: torch.Tensor, stretch: float,
            gen: torch.Generator) -> torch.Tensor:
    """A batch of random time crops, each stretched in frequency by its own random factor.

    Gain needs no augmentation (features are normalised per clip). The stretch moves every
    tone by the same ratio, as a different rpm would, so the net learns the shaft-order
    pattern rather than absolute frequencies.
    """
    frames = min(frames, min(s.shape[-1] for s in specs))
    crops = []
    for s in specs:
        start = int(torch.randint(s.shape[-1] - frames + 1, (1,), generator=gen))
        crops.append(s[:, start:start + frames])
    x = torch.stack(crops)
    if stretch > 0:
        span = math.log1p(stretch)
        factors = torch.exp((torch.rand(len(specs), generator=gen) * 2 - 1) * span)
        x = stretch_frequency(x, freqs, factors)
    return x


def stretch_frequency(x: torch.Tensor, freqs: torch.Tensor, factors: torch.Tensor) -> torch.Tensor:
    """out[b, i] = x[b] read at frequency freqs[i] / factors[b] (linear interpolation, edges
    held)."""
    query = freqs[None, :] / factors[:, None]
    upper = torch.searchsorted(freqs, query).clamp(1, len(freqs) - 1)
    lower = upper - 1
    w = ((query - freqs[lower]) / (freqs[upper] - freqs[lower])).clamp(0.0, 1.0)
    index = lambda i: i[:, :, None].expand(-1, -1, x.shape[-1])  # noqa: E731
    return x.gather(1, index(lower)) * (1 - w[..., None]) + x.gather(1, index(upper)) * w[..., None]
