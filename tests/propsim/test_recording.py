"""The recording chain of propsim/physics/recording.py, checked by FFT on rendered clips."""

import copy

import numpy as np
import pytest
from scipy import signal
from spectrum import power_spectrum

from propsim.datasets.airframe import AIRFRAMES, parse_airframe
from propsim.datasets.recipe import sample_recipe
from propsim.io.errors import UserError
from propsim.io.schema import load_yaml_file
from propsim.physics.recording import CODEC_FRAME, codec, overlap_added, short_time_spectra
from propsim.physics.synth import render

FS = 16000
OFF = {"highpass_hz": [1.0, 1.0], "resonance_db": [0.0, 0.0], "lowpass_hz": [7900.0, 7900.0],
       "compression_ratio": [1.0, 1.0], "dc_offset": [0.0, 0.0], "clip_level": [1.0, 1.0],
       "wind_db": [-120.0, -120.0], "codec_step_db": [0.0, 0.0]}


def chained(**on):
    data = load_yaml_file(AIRFRAMES / "quad_a.yaml")
    data["recording"] = {**OFF, **{k: [v, v] for k, v in on.items()}}
    return parse_airframe(data, "quad_a with a recorder")


def band_power_db(x, low, high):
    freqs, power = power_spectrum(x - x.mean(), FS)
    return 10 * np.log10(power[(freqs >= low) & (freqs < high)].sum() + 1e-30)


def pair(**on):
    """A clip through the chain with ``on`` set, and the same recipe with everything off."""
    recipe = sample_recipe(chained(**on), "healthy", "medium", 3, 2.0)
    plain = copy.deepcopy(recipe)
    plain["recording"] = sample_recipe(chained(), "healthy", "medium", 3, 2.0)["recording"]
    return render(recipe), render(plain)


def test_an_airframe_without_a_recorder_has_no_chain_in_its_recipe(quad_a):
    assert "recording" not in sample_recipe(quad_a, "healthy", "medium", 1)
    assert "recording" not in quad_a.to_dict()


def test_the_capsule_vent_takes_the_low_end_and_the_band_limit_the_top():
    chain, plain = pair(highpass_hz=300.0, lowpass_hz=3400.0)
    assert band_power_db(chain, 20, 100) < band_power_db(plain, 20, 100) - 15
    assert band_power_db(chain, 5000, 7900) < band_power_db(plain, 5000, 7900) - 30
    assert abs(band_power_db(chain, 700, 2000) - band_power_db(plain, 700, 2000)) < 1.5


def test_wind_buffeting_raises_the_low_frequencies_only():
    chain, plain = pair(wind_db=-6.0)
    assert band_power_db(chain, 20, 150) > band_power_db(plain, 20, 150) + 10
    assert abs(band_power_db(chain, 1500, 4000) - band_power_db(plain, 1500, 4000)) < 1.0


def test_dc_offset_and_clipping_and_the_codec_floor():
    chain, _ = pair(dc_offset=0.01, clip_level=0.05)
    assert chain.mean() > 0.004 and np.abs(chain).max() <= 0.05 + 1e-6
    coded, plain = pair(codec_step_db=6.0, codec_floor_db=-15.0)
    assert not np.allclose(coded, plain, atol=1e-4)
    assert band_power_db(coded, 6000, 7900) < band_power_db(plain, 6000, 7900) - 3


def test_the_chain_is_drawn_per_clip_and_renders_the_same_twice():
    frame = chained(wind_db=-20.0)
    a = sample_recipe(parse_airframe({**load_yaml_file(AIRFRAMES / "quad_a.yaml"),
                                      "recording": {}}, "x"), "healthy", "low", 1)
    b = sample_recipe(parse_airframe({**load_yaml_file(AIRFRAMES / "quad_a.yaml"),
                                      "recording": {}}, "x"), "healthy", "low", 2)
    assert a["recording"] != b["recording"]
    recipe = sample_recipe(frame, "prop_a", "low", 1, 1.0)
    assert np.array_equal(render(recipe), render(copy.deepcopy(recipe)))


def test_a_bad_recording_range_names_file_key_and_reason():
    data = load_yaml_file(AIRFRAMES / "quad_a.yaml")
    data["recording"] = {"clip_level": [0.5, 2.0]}
    with pytest.raises(UserError, match="x.yaml: recording.clip_level: must be at most 1"):
        parse_airframe(data, "x.yaml")


@pytest.mark.parametrize("n", [1600, 16000, 20001, 32768])
def test_the_codec_frames_are_scipys_stft_and_istft_bit_for_bit(n):
    x = np.random.default_rng(n).standard_normal(n)
    spectra = short_time_spectra(x)
    assert np.array_equal(spectra, signal.stft(x, 16000, nperseg=CODEC_FRAME)[2].T)
    altered = spectra * np.exp(1j * np.linspace(0, 3, spectra.shape[1]))  # not a plain inverse
    want = signal.istft(altered.T, 16000, nperseg=CODEC_FRAME)[1][:n]
    assert np.array_equal(overlap_added(altered, n), want)


def test_a_clip_shorter_than_a_codec_frame_is_coded_whole():
    x = np.random.default_rng(4).standard_normal(CODEC_FRAME - 112) * 0.1
    chain = {"codec_step_db": 3.0, "codec_floor_db": -60.0}
    coded = codec(x, chain, 4000)
    assert coded.shape == x.shape and np.all(np.isfinite(coded))
    assert np.corrcoef(coded, x)[0, 1] > 0.9  # quantised, not lost
