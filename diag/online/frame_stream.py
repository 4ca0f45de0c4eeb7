"""A streaming model (streamnet, diag/core/streaming_model.py) fed frame by frame: each frame
is encoded once, whatever the number of windows it falls in.

- ``FrameStream``: the live detector's path. Every hop's new frames go through the model's
  ``step`` (torch) or the exported step graph (ONNX Runtime), which keeps the ring of frame
  maps and the convolutions' context; the window's probabilities are the step's answer.
- ``FrameSpan`` and ``span_probabilities``: a batch of windows of a recording or a flight
  (``hop_windows``, ``replay``) as the run of frames under them and where each window starts.
  torch encodes the run once and pools each window's maps (the head per hop); ONNX Runtime
  steps through the windows in order, one small step per window.

The model sees each frame as ``log10(power / mean square + eps)``, normalised by the mean
square of that frame's own samples. The window path (``FrameRing.spectrogram``) normalises by
the window's mean square and removes the window's mean log power instead: both shift every
frame of a window by one constant (eps apart, 1e-10 below unit power), which the model's
per-frame whitening removes, so the two paths give the same probabilities to float rounding
(tests/diag/online/test_frame_stream.py).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class FrameSpan(NamedTuple):
    frames: object  # (bins, frames) log power per frame, torch or numpy like the frame ring's
    first: np.ndarray  # first frame of each window, within ``frames``


def streams_frames(loaded) -> bool:
    """Whether the loaded model (torch or ONNX Runtime) encodes frames once."""
    if hasattr(loaded, "run_step"):  # an exported step graph
        return True
    if getattr(loaded, "backend", "torch") != "torch":  # ONNX Runtime: no torch imported here
        return False
    from diag.core.streaming_model import is_streaming

    return is_streaming(loaded)


def frame_log_power(power, mean_square, eps: float):
    """The model's input frames: (bins, frames) band power over each frame's own mean square
    (frames,), in log10, in torch or numpy like ``power``."""
    if isinstance(power, np.ndarray):
        scale = np.maximum(np.asarray(mean_square, np.float64), 1e-24).astype(np.float32)
        return np.log10(power / scale + np.float32(eps))
    import torch

    scale = torch.as_tensor(np.maximum(mean_square, 1e-24), dtype=torch.float32)
    return torch.log10(power / scale + eps)


def frame_mean_squares(energy: np.ndarray, frames: int, n_fft: int, hop: int,
                       first: int = 0) -> np.ndarray:
    """Mean square of the samples under each of ``frames`` frames from frame ``first``, from
    prefix sums of squares ``energy`` (energy[i]: the sum over samples before i)."""
    starts = (first + np.arange(frames)) * hop
    return (energy[starts + n_fft] - energy[starts]) / n_fft


class FrameStream:
    """The live state of a streaming model: ``push`` each hop's new frames, then
    ``probabilities`` is the model's answer for the window ending at the newest frame (right
    once the detector's window has filled)."""

    def __init__(self, loaded):
        self.loaded = loaded
        self.reset()

    def reset(self) -> None:
        model = self.loaded.model
        self.state = model.initial_state() if model is not None else self.loaded.initial_state()
        self.probs = None

    def push(self, power, mean_square) -> None:
        """The new frames' band power (bins, new) and their samples' mean squares (new,)."""
        if power.shape[-1] == 0:
            return
        frames = frame_log_power(power, mean_square, self.loaded.features.eps)
        model = self.loaded.model
        if model is None:
            self.probs, self.state = self.loaded.run_step(frames, self.state)
            return
        import torch

        with torch.inference_mode():
            logits, self.state = model.step(frames[None], self.state)
            self.probs = logits.softmax(dim=1)[0].numpy()

    def probabilities(self) -> np.ndarray:
        return self.probs


def span_probabilities(loaded, span: FrameSpan) -> np.ndarray:
    """Class probabilities (windows, classes) of the windows of ``span`` (each as long as the
    model's window), each frame encoded once."""
    model = loaded.model
    if model is None:
        return _stepped(loaded, span)
    import torch

    with torch.inference_mode():
        last = int(span.first[-1]) + model.fixed_frames
        maps = model.encode(span.frames[None, :, int(span.first[0]):last])
        logits = model.window_logits(maps, span.first - span.first[0])
        return logits.softmax(dim=1).numpy()


def _stepped(loaded, span: FrameSpan) -> np.ndarray:
    """ONNX Runtime: the first window in one step from an empty stream, then each later one
    in one step of the frames it adds (from an empty stream again after a gap)."""
    size, state, done, probs, out = loaded.fixed_frames, None, None, None, []
    for start in span.first.tolist():
        end = start + size
        if done is None or start > done:
            state, fresh = loaded.initial_state(), span.frames[:, start:end]
        else:
            fresh = span.frames[:, done:end]
        if fresh.shape[1]:
            probs, state = loaded.run_step(fresh, state)
        done = end
        out.append(probs)
    return np.stack(out)
