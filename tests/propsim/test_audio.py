import numpy as np
import pytest
import soundfile as sf

from propsim.io.audio import load_audio
from propsim.io.errors import UserError


def _tone(freq, rate, seconds=1.0):
    t = np.arange(int(rate * seconds)) / rate
    return np.sin(2 * np.pi * freq * t).astype(np.float32)


def test_mono_float32_at_the_file_rate(tmp_path):
    sf.write(tmp_path / "a.wav", _tone(440, 16000), 16000, subtype="FLOAT")
    x = load_audio(tmp_path / "a.wav", 16000)
    assert x.dtype == np.float32 and x.shape == (16000,)


def test_stereo_is_mixed_down(tmp_path):
    left, right = _tone(440, 16000), np.zeros(16000, np.float32)
    sf.write(tmp_path / "s.wav", np.stack([left, right], axis=1), 16000, subtype="FLOAT")
    x = load_audio(tmp_path / "s.wav", 16000)
    assert x.shape == (16000,)
    np.testing.assert_allclose(x, left / 2, atol=1e-6)


def test_other_rates_are_resampled_keeping_the_tone(tmp_path):
    sf.write(tmp_path / "r.wav", _tone(1000, 44100), 44100, subtype="FLOAT")
    x = load_audio(tmp_path / "r.wav", 16000)
    assert x.shape == (16000,)
    spectrum = np.abs(np.fft.rfft(x * np.hanning(len(x))))
    assert abs(np.argmax(spectrum) * 16000 / len(x) - 1000) <= 1


def test_unreadable_file(tmp_path):
    bad = tmp_path / "bad.wav"
    bad.write_text("not audio")
    with pytest.raises(UserError, match="bad.wav: cannot read audio"):
        load_audio(bad, 16000)


def test_missing_file(tmp_path):
    with pytest.raises(UserError, match="cannot read audio"):
        load_audio(tmp_path / "nothing.wav", 16000)


def test_empty_file(tmp_path):
    sf.write(tmp_path / "e.wav", np.zeros(0, np.float32), 16000, subtype="FLOAT")
    with pytest.raises(UserError, match="empty"):
        load_audio(tmp_path / "e.wav", 16000)


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_nan_or_infinite_samples(tmp_path, bad):
    x = _tone(440, 16000)
    x[100] = bad
    sf.write(tmp_path / "n.wav", x, 16000, subtype="FLOAT")
    with pytest.raises(UserError, match="NaN or infinite"):
        load_audio(tmp_path / "n.wav", 16000)
