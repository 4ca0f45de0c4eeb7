"""The model's judge of many spectrogram windows at once, for the replay of whole flights.

ONNX Runtime runs propnet's graph about twice as fast as torch on one CPU core (it fuses each
batch norm into its convolution and plans the memory once; bench/bench_onnx.py), and the model
is most of a replay's cost. So a ``.pt`` model is traced once per process to the graph that
``diag export`` writes and judged by ONNX Runtime when it is installed; class probabilities
agree with torch's to about 1e-7 (tests/diag/online/test_window_judge.py). ``runtime="torch"``
keeps the torch path, as does a machine without ONNX Runtime.
"""

from __future__ import annotations

import numpy as np
import torch

from diag.core.streaming_model import is_streaming

RUNTIMES = ("auto", "onnxruntime", "torch")


class TorchJudge:
    name = "torch"

    def __init__(self, model):
        self.model = model

    @torch.inference_mode()
    def __call__(self, windows: np.ndarray) -> np.ndarray:
        """Class probabilities (batch, classes), float64, of windows (batch, bins, frames)."""
        logits = self.model(torch.as_tensor(windows))
        return logits.softmax(dim=1).double().numpy()


class OnnxJudge:
    name = "onnxruntime"

    def __init__(self, loaded, threads: int | None = None):
        # Without ONNX Runtime this raises ImportError, and window_judge falls back to torch.
        import onnxruntime  # noqa: F401

        from diag.core.onnx_export import onnx_graph_bytes
        from diag.core.onnx_model import INPUT, OUTPUT, runtime_session

        self.session = runtime_session(onnx_graph_bytes(loaded), threads)
        self.input, self.output = INPUT, OUTPUT

    def __call__(self, windows: np.ndarray) -> np.ndarray:
        batch = np.ascontiguousarray(windows, dtype=np.float32)
        return self.session.run([self.output], {self.input: batch})[0].astype(np.float64)


def window_judge(loaded, runtime: str = "auto", threads: int | None = None):
    """A judge for ``loaded`` (a torch ``LoadedModel``): ONNX Runtime under ``auto`` where it
    is installed, else torch. ``threads``: ONNX Runtime's threads (None: its own choice)."""
    if runtime not in RUNTIMES:
        raise ValueError(f"runtime: one of {RUNTIMES}, got {runtime!r}")
    # A streaming model's export is its step graph, not a window judge; its replay encodes
    # each frame once in torch (frame_stream.span_probabilities), which needs no judge.
    if runtime != "torch" and not is_streaming(loaded):
        try:
            return OnnxJudge(loaded, threads)
        except ImportError:
            if runtime == "onnxruntime":
                raise
    return TorchJudge(loaded.model)
