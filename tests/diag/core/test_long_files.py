"""Files of any length: short ones judged whole exactly as before, long ones in blocks."""

import numpy as np
import pytest
import soundfile as sf
import torch

from diag.core.evaluate import predict
from diag.core.features import FeatureSettings, clip_spectrogram
from diag.core.long_files import file_probabilities
from diag.core.model_file import as_loaded, save_model
from diag.core.models import build_model, clip_probabilities
from propsim.io import audio_blocks


def _flight(path, seconds, rate=16000, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(int(rate * seconds)) / rate
    x = sum(0.1 * np.sin(2 * np.pi * f * t) for f in (80, 160, 320, 1170))
    x = x + 0.02 * rng.standard_normal(len(t))
    sf.write(path, x.astype(np.float32), rate, subtype="FLOAT")
    return path


@pytest.fixture(scope="module")
def paper_cnn(tmp_path_factory):
    torch.manual_seed(0)
    features = FeatureSettings()
    path = tmp_path_factory.mktemp("long") / "cnn.pt"
    return save_model(path, build_model("paper_cnn", n_freq=features.n_bins, n_frames=29),
                      "paper_cnn", features, ["healthy", "faulty"], {"window_s": 1.0})


@pytest.mark.slow
def test_short_files_give_exactly_the_whole_clip_figure(untrained, paper_cnn, tmp_path):
    files = [_flight(tmp_path / "a.wav", 3.0), _flight(tmp_path / "b.wav", 2.0, 48000, 1)]
    for model in (untrained, paper_cnn):
        loaded = as_loaded(model)
        specs = [clip_spectrogram(f, loaded.features) for f in files]
        probs, extra = file_probabilities(loaded, files)
        assert torch.equal(probs, clip_probabilities(loaded.model, specs)) and extra == {}
    assert set(predict(untrained, files)[0]) == {"path", "p_faulty", "predicted", "tone_db"}


@pytest.mark.slow
def test_a_long_file_is_the_mean_over_the_same_windows(paper_cnn, tmp_path, monkeypatch):
    path = _flight(tmp_path / "long.wav", 12.0, 48000)
    loaded = as_loaded(paper_cnn)
    whole = clip_probabilities(loaded.model, [clip_spectrogram(path, loaded.features)])
    n_windows = (loaded.features.frames(12 * 16000) - 29) // 14 + 1
    monkeypatch.setattr(audio_blocks, "LONG_S", 5.0)
    monkeypatch.setattr(audio_blocks, "BLOCK", 40_000)
    [row] = predict(paper_cnn, [path])
    assert row["windows"] == n_windows
    # Each block is normalised on its own, so the figure is close to, not equal to, one clip's.
    assert row["p_faulty"] == pytest.approx(float(whole[0, 1]), abs=0.01)
    assert row["p_faulty"] <= row["max_p_faulty"] <= 1.0


def test_long_files_are_checked_whole_before_judging(untrained, tmp_path, monkeypatch):
    monkeypatch.setattr(audio_blocks, "LONG_S", 1.0)
    x = np.full(16000 * 3, 0.1, np.float32)
    x[-5] = np.inf
    sf.write(tmp_path / "inf.wav", x, 16000, subtype="FLOAT")
    row = predict(untrained, [tmp_path / "inf.wav"])[0]
    assert "inf.wav: audio holds NaN or infinite" in row["error"]
    sf.write(tmp_path / "quiet.wav", np.zeros(16000 * 3, np.float32), 16000, subtype="FLOAT")
    assert "quiet.wav: silent" in predict(untrained, [tmp_path / "quiet.wav"])[0]["error"]
    sf.write(tmp_path / "low.wav", np.full(16000 * 3, 0.1, np.float32), 4000, subtype="FLOAT")
    assert "low.wav: sampled at 4000 Hz" in predict(untrained, [tmp_path / "low.wav"])[0]["error"]
