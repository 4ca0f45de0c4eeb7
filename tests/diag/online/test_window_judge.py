"""The replay's window judge: ONNX Runtime gives torch's class probabilities, torch stays."""

import numpy as np
import pytest
import torch

from diag.core.model_file import load_model
from diag.online.window_judge import window_judge


def test_onnx_runtime_judges_windows_as_torch_does(untrained):
    loaded = load_model(untrained)
    windows = np.random.default_rng(0).normal(0, 1, (5, loaded.features.n_bins, 28))
    windows = windows.astype(np.float32)
    fast, plain = window_judge(loaded, "onnxruntime", threads=1), window_judge(loaded, "torch")
    assert (fast.name, plain.name) == ("onnxruntime", "torch")
    assert not loaded.model.training  # tracing left the torch model as it was (dropout off)
    with torch.inference_mode():
        expected = loaded.model(torch.as_tensor(windows)).softmax(dim=1).double().numpy()
    np.testing.assert_array_equal(plain(windows), expected)  # torch: the same numbers
    np.testing.assert_allclose(fast(windows), expected, atol=1e-5)
    assert fast(windows).shape == (5, len(loaded.classes))


def test_unknown_runtime_is_refused(untrained):
    with pytest.raises(ValueError, match="runtime"):
        window_judge(load_model(untrained), "tvm")
