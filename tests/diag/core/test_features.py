import numpy as np
import pytest
import soundfile as sf
import torch

from diag.core.feature_settings import check_features
from diag.core.features import FeatureSettings, bin_frequencies, clip_spectrogram, spectrogram
from propsim.io.errors import UserError


def _tone(freq, rate=16000, seconds=1.0, amplitude=0.5):
    t = np.arange(int(rate * seconds)) / rate
    return (amplitude * np.sin(2 * np.pi * freq * t)).astype(np.float32)


def test_defaults_resolve_shaft_orders():
    s = FeatureSettings()
    assert s.sample_rate / s.n_fft < 10  # Hz per bin, well under the 70 Hz between shaft orders
    assert bin_frequencies(s)[0] >= s.fmin_hz and bin_frequencies(s)[-1] <= s.fmax_hz


@pytest.mark.parametrize("freq", [140.625, 1000.0, 3000.0])
def test_pure_tone_peaks_in_its_bin(freq):
    s = FeatureSettings()
    spec = spectrogram(_tone(freq), s)
    assert spec.shape == (s.n_bins, s.frames(16000))
    row = int(spec.mean(dim=1).argmax())
    assert bin_frequencies(s)[row] == pytest.approx(freq, abs=s.sample_rate / s.n_fft / 2)


@pytest.mark.parametrize("scale", ["mel", "log"])
def test_filterbank_scales_peak_near_the_tone(scale):
    s = FeatureSettings(scale=scale, n_mels=96)
    spec = spectrogram(_tone(1000.0), s)
    assert spec.shape[0] == 96
    centre = bin_frequencies(s)[int(spec.mean(dim=1).argmax())]
    assert abs(np.log(centre / 1000.0)) < 0.05


@pytest.mark.slow
def test_recording_gain_does_not_matter():
    rng = np.random.default_rng(0)
    x = (_tone(300) + 0.05 * rng.standard_normal(16000)).astype(np.float32)
    a, b = spectrogram(x, FeatureSettings()), spectrogram(x * 0.01, FeatureSettings())
    torch.testing.assert_close(a, b, atol=1e-3, rtol=0)
    assert abs(float(a.mean())) < 1e-4


def test_clip_shorter_than_one_window():
    with pytest.raises(UserError, match="shorter than one analysis window"):
        spectrogram(np.zeros(2047, np.float32), FeatureSettings())


def test_settings_round_trip_and_reject_unknown_keys():
    s = FeatureSettings(n_fft=1024, hop=256, scale="mel", n_mels=64)
    assert FeatureSettings.from_dict(s.to_dict()) == s
    with pytest.raises(UserError, match="unknown key"):
        FeatureSettings.from_dict({**s.to_dict(), "window": "hamming"})


def test_settings_without_order_tracking_keep_the_dict_they_always_had():
    # Model files and ONNX metadata made before order tracking existed hold exactly these keys.
    before = ["sample_rate", "n_fft", "hop", "fmin_hz", "fmax_hz", "scale", "n_mels", "eps"]
    assert list(FeatureSettings().to_dict()) == before
    assert FeatureSettings.from_dict(FeatureSettings().to_dict()).order_bpf_hz == 0.0
    tracked = FeatureSettings(order_bpf_hz=128.0)
    assert FeatureSettings.from_dict(tracked.to_dict()) == tracked


def test_a_model_on_order_tracked_clips_refuses_plain_ones():
    with pytest.raises(UserError, match="order_bpf_hz 128.0 \\(model\\) vs 0.0"):
        check_features(FeatureSettings(order_bpf_hz=128.0), FeatureSettings())


@pytest.mark.parametrize("bad", [dict(fmax_hz=9000.0), dict(hop=0), dict(scale="bark"),
                                 dict(fmin_hz=100.0, fmax_hz=50.0), dict(order_bpf_hz=-1.0),
                                 dict(order_bpf_hz=5.0), dict(order_bpf_hz=4000.0)])
def test_bad_settings(bad):
    with pytest.raises(UserError, match="feature settings"):
        FeatureSettings(**bad)


def test_clip_spectrogram_resamples_and_names_the_file(tmp_path):
    sf.write(tmp_path / "a.wav", _tone(500, 32000), 32000, subtype="FLOAT")
    spec = clip_spectrogram(tmp_path / "a.wav", FeatureSettings())
    assert (bin_frequencies(FeatureSettings())[int(spec.mean(1).argmax())]
            == pytest.approx(500, abs=4))
    sf.write(tmp_path / "short.wav", _tone(500, seconds=0.05), 16000, subtype="FLOAT")
    with pytest.raises(UserError, match="short.wav: clip is 800 samples"):
        clip_spectrogram(tmp_path / "short.wav", FeatureSettings())


def test_rate_too_low_for_the_band(tmp_path):
    sf.write(tmp_path / "low.wav", _tone(500, 4000), 4000, subtype="FLOAT")
    with pytest.raises(UserError, match="low.wav: sampled at 4000 Hz"):
        clip_spectrogram(tmp_path / "low.wav", FeatureSettings())
