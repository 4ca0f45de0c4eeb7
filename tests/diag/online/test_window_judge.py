"""The replay's window judge: ONNX Runtime gives torch's class probabilities, torch stays."""

import numpy as np
import pytest
import torch

from diag.core.model_file import load_model
from diag.online.window_judge import window_judge
from tests.diag.online.signals import flight_like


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


def test_the_baseline_clips_judged_by_onnx_runtime_get_torchs_probabilities(untrained):
    from diag.core.features import spectrogram
    from diag.core.models import clip_probabilities
    from diag.online.detect import StreamingDetector
    from diag.online.latency_baselines import baseline_alarm

    detector = StreamingDetector(untrained, calibrated=False)
    samples = flight_like(24.0)
    size = 6 * detector.features.sample_rate
    specs = [spectrogram(samples[i:i + size], detector.features) for i in range(0, 4 * size, size)]
    fast = window_judge(detector.loaded, "onnxruntime", threads=1)
    np.testing.assert_allclose(fast(torch.stack(specs).numpy()),
                               clip_probabilities(detector.model, specs).numpy(), atol=1e-5)
    # and so the same clip is the first called faulty (or none is) either way
    assert baseline_alarm(detector, samples, 6.0, fast) == baseline_alarm(detector, samples, 6.0)
