"""Which runtime opens a model: an ``.onnx`` file goes to ONNX Runtime (no torch), anything
else to the torch model file. Both give an object with ``features``, ``classes``,
``train_config``, ``name``, ``path``, ``backend``, ``fixed_frames``, ``model`` (the torch
module, or None) and ``window_probabilities(windows)``."""

from __future__ import annotations

from pathlib import Path


def is_onnx(model) -> bool:
    return isinstance(model, (str, Path)) and Path(model).suffix.lower() == ".onnx"


def open_model(model):
    """A path or an already loaded model, loaded by the runtime its kind needs."""
    if is_onnx(model):
        from diag.core.onnx_model import load_onnx_model

        return load_onnx_model(model)
    if hasattr(model, "window_probabilities"):
        return model
    from diag.core.model_file import as_loaded

    return as_loaded(model)
