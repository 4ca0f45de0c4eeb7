import numpy as np
import pytest

from diag.core.features import FeatureSettings, spectrogram
from diag.core.numpy_features import spectrogram as numpy_spectrogram
from propsim.io.errors import UserError


def _tones(seconds=1.5, rate=16000, seed=0):
    t = np.arange(int(seconds * rate)) / rate
    noise = np.random.default_rng(seed).normal(0, 0.05, len(t))
    return (0.3 * np.sin(2 * np.pi * 160 * t) + 0.1 * np.sin(2 * np.pi * 80 * t) + noise) * 0.01


@pytest.mark.parametrize("settings", [FeatureSettings(), FeatureSettings(scale="mel", n_mels=64),
                                      FeatureSettings(scale="log", n_mels=48, hop=256),
                                      FeatureSettings(order_bpf_hz=128.0)])
def test_numpy_spectrogram_matches_torch(settings):
    x = _tones()
    ours, torch_made = numpy_spectrogram(x, settings), spectrogram(x, settings).numpy()
    assert ours.dtype == np.float32 and ours.shape == torch_made.shape
    # Float rounding only: torch's FFT runs in float32 (log10 units, so 1e-3 is 0.01 dB).
    assert np.abs(ours - torch_made).max() < 1e-3


def test_short_clip_is_refused_as_in_torch():
    with pytest.raises(UserError, match="shorter than one analysis window"):
        numpy_spectrogram(np.ones(100), FeatureSettings())
