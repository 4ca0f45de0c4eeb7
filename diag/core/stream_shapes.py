"""The shapes of a streamnet's stream state, from its arguments alone and with no torch: the
model (diag/core/streaming_model.py) builds its state from them, and the ONNX Runtime path
(diag/core/onnx_stream.py) checks an exported step graph's state against them."""

from __future__ import annotations


def receptive_frames(time_kernels) -> int:
    """Frames one frame map depends on: itself and the context of every block."""
    return 1 + sum(int(k) - 1 for k in time_kernels)


def ring_frames(window_frames: int, time_kernels) -> int:
    """Frame maps a window of ``window_frames`` holds whole: the ring's length."""
    return window_frames - receptive_frames(time_kernels) + 1


def state_shapes(n_freq: int, channels, time_kernels, window_frames: int,
                 batch: int = 1) -> list[tuple[int, ...]]:
    """The ring (batch, last channels, bands, ring frames), then the context (batch, channels
    in, rows, time_kernel - 1) of each block that has one. Each block halves the rows
    (frequency stride 2, kernel 3, padding 1)."""
    rows, contexts = int(n_freq), []
    for c_in, kernel in zip([1, *channels[:-1]], time_kernels):
        if kernel > 1:
            contexts.append((batch, int(c_in), rows, int(kernel) - 1))
        rows = (rows - 1) // 2 + 1
    ring = (batch, int(channels[-1]), rows, ring_frames(window_frames, time_kernels))
    return [ring, *contexts]
