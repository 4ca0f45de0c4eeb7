"""Class 8: silent wrong answers are refused with one line."""

import numpy as np
import pytest
import soundfile as sf

from diag.cli import main
from tests.propsim.hostile import refused


@pytest.mark.parametrize("scale, match", [(0.0, "silent"), (1e-40, "silent"), (1e-6, "silent"),
                                          (1e30, "peak")])
@pytest.mark.parametrize("command", ["predict", "watch"])
def test_silence_and_absurd_levels(tmp_path, capsys, untrained, scale, match, command):
    wav = tmp_path / "x.wav"
    noise = np.random.default_rng(0).standard_normal(16000 * 3)
    sf.write(wav, (noise * scale).astype(np.float32), 16000, subtype="FLOAT")
    refused(capsys, main, [command, "--model", untrained, wav], match)


@pytest.mark.parametrize("rate, match", [(1, "1000"), (4000, "sampled at 4000")])
@pytest.mark.parametrize("command", ["predict", "watch"])
def test_watch_and_predict_check_the_rate(tmp_path, capsys, untrained, rate, match, command):
    wav = tmp_path / "x.wav"
    sf.write(wav, np.random.default_rng(0).standard_normal(rate * 5).astype(np.float32), rate)
    refused(capsys, main, [command, "--model", untrained, wav], match)


def test_a_hop_longer_than_the_file_is_refused(tmp_path, capsys, untrained):
    wav = tmp_path / "x.wav"
    sf.write(wav, np.random.default_rng(0).standard_normal(16000 * 2).astype(np.float32), 16000)
    refused(capsys, main, ["watch", "--model", untrained, wav, "--hop-s", "10"], "longer than")


def test_import_refuses_1_hz(tmp_path, capsys):
    wav = tmp_path / "slow.wav"
    sf.write(wav, np.ones(100, np.float32), 1)
    main(["import", str(wav), "--out", str(tmp_path / "d"), "--label", "healthy"])
    assert not (tmp_path / "d").exists()


def test_latency_refuses_a_half_second_flight(capsys, untrained):
    refused(capsys, main, ["latency", "--model", untrained, "--airframe", "quad_b",
                           "--episodes", "2", "--flight-s", "0.5"], "flight_s")
