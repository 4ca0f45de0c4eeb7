"""``diag export`` of a streamnet: its ``step`` traced to ONNX with the stream state as
explicit inputs and outputs (the graph ``onnx_stream`` opens on ONNX Runtime)."""

from __future__ import annotations

import warnings

import torch
from torch import nn

from diag.core.onnx_model import OUTPUT
from diag.core.onnx_stream import FRAMES, NEXT, state_names

OPSET = 17


class _Step(nn.Module):
    """One step of the stream and its softmax: frames and state in, probabilities and the
    next state out."""

    def __init__(self, model: nn.Module):
        super().__init__()
        self.model = model

    def forward(self, frames: torch.Tensor, *state: torch.Tensor):
        logits, state = self.model.step(frames, state)
        return (logits.softmax(dim=1), *state)


def trace_step(loaded, path) -> None:
    """The step graph of ``loaded`` (a streamnet) written to ``path`` (a name or a binary file
    object); any number of new frames per step."""
    model = loaded.model.eval()
    state = model.initial_state()
    names = state_names(len(state))
    example = torch.zeros(1, loaded.features.n_bins, 3)
    try:
        # enable_grad: the layers as built (avg_pool2d), not the inference shortcut
        with torch.enable_grad(), warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            warnings.simplefilter("ignore", torch.jit.TracerWarning)
            target = str(path) if not hasattr(path, "write") else path
            torch.onnx.export(_Step(model), (example, *state), target, dynamo=False,
                              opset_version=OPSET, input_names=[FRAMES, *names],
                              output_names=[OUTPUT, *[n + NEXT for n in names]],
                              dynamic_axes={FRAMES: {2: "new_frames"}})
    finally:
        model.eval()
