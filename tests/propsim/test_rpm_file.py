"""The rpm of a long file in two passes of blocks equals the whole file's."""

import numpy as np
import pytest
import soundfile as sf

from propsim.io import audio_blocks
from propsim.io.audio import read_audio
from propsim.io.errors import UserError
from propsim.listening.rpm import track_rpm
from propsim.listening.rpm_file import track_rpm_file


def _rotor(path, seconds, fs=16000):
    t = np.arange(int(fs * seconds)) / fs
    phase = 2 * np.pi * np.cumsum(160 + 5 * np.sin(2 * np.pi * t / 4)) / fs
    x = sum(np.sin(k * phase) / k for k in range(1, 6)) * 0.05
    x = x + 0.01 * np.random.default_rng(0).standard_normal(len(t))
    sf.write(path, x.astype(np.float32), fs, subtype="FLOAT")
    return path


def test_a_long_file_gives_the_whole_file_track(tmp_path, monkeypatch):
    path = _rotor(tmp_path / "flight.wav", 9.3)
    samples, rate = read_audio(path)
    whole = track_rpm(samples, rate, 2)
    monkeypatch.setattr(audio_blocks, "LONG_S", 2.0)
    monkeypatch.setattr(audio_blocks, "BLOCK", 10_000)
    blocked = track_rpm_file(path, 2)
    np.testing.assert_array_equal(blocked.times_s, whole.times_s)
    np.testing.assert_allclose(blocked.bpf_hz, whole.bpf_hz, rtol=1e-9)


def test_a_short_file_is_refused_under_a_tenth_of_a_second(tmp_path):
    sf.write(tmp_path / "tiny.wav", np.full(800, 0.1, np.float32), 16000, subtype="FLOAT")
    with pytest.raises(UserError, match="the rpm needs 0.1 s"):
        track_rpm_file(tmp_path / "tiny.wav", 2)
