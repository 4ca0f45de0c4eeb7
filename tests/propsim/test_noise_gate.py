"""Noise files at the gate: a long file is read around each clip's excerpt only (memory bounded
by the clip, not the recording), and a file too short to be noise is refused in one line."""

import numpy as np
import pytest
import soundfile as sf

from propsim.datasets.noise_bank import load_noise_bank
from propsim.io.errors import UserError
from propsim.physics import noise_mix


def _step(folder, name, offset_s):
    return {"bank": str(folder), "file": name, "offset_s": offset_s, "snr_db": 0.0}


@pytest.mark.parametrize("rate, subtype", [(16000, "FLOAT"), (44100, "PCM_16"), (8000, "FLOAT")])
def test_a_long_file_is_read_around_its_excerpt_only(tmp_path, monkeypatch, rate, subtype):
    x = 0.1 * np.random.default_rng(1).standard_normal(rate * 12) + 0.03  # a DC offset too
    sf.write(tmp_path / "long.wav", x, rate, subtype=subtype)
    steps = [_step(tmp_path, "long.wav", s) for s in (0.0, 3.3, 11.2)]  # the last one loops
    whole = [noise_mix.noise_excerpt(s, 16000, 16000).copy() for s in steps]  # held whole
    noise_mix._NOISE_FILES._arrays.clear()

    monkeypatch.setattr(noise_mix, "LONG_NOISE_BYTES", 8 * 16000 * 5)  # now a long file
    monkeypatch.setattr(noise_mix, "BLOCK", 4096)
    monkeypatch.setattr(noise_mix, "read_audio", None)  # never read whole
    asked, blocks = [], []
    real = noise_mix.mono_blocks

    def spy(path, block, start=0, stop=None, dtype="float32"):
        asked.append((start, stop))
        for b in real(path, block, start, stop, dtype):
            blocks.append(len(b))
            yield b

    monkeypatch.setattr(noise_mix, "mono_blocks", spy)
    for step, expected in zip(steps, whole):
        got = noise_mix.noise_excerpt(step, 16000, 16000)
        # Exact but for the mean removed: the file's own, not that of the file resampled
        # whole (the filter's edges move it by up to ~1e-7 when the rates differ).
        assert np.std(got - expected) < 1e-12 and abs(np.mean(got - expected)) < 1e-6
    assert max(blocks) <= 4096  # the mean too is taken a block at a time
    excerpts = [(a, b) for a, b in asked if b is not None]
    assert excerpts and all(b - a <= rate * 1.05 + 2000 for a, b in excerpts)  # ~1 s, not 12
    assert len(noise_mix._NOISE_FILES) == 0  # and nothing of it is held


def test_a_short_file_keeps_todays_exact_samples(tmp_path):
    x = 0.1 * np.random.default_rng(2).standard_normal(22050)
    sf.write(tmp_path / "a.wav", x, 22050)
    got = noise_mix.noise_excerpt(_step(tmp_path, "a.wav", 0.2), 4000, 16000)
    samples = noise_mix.resample(sf.read(tmp_path / "a.wav", dtype="float64")[0], 22050, 16000)
    start = int(round(0.2 * 16000))
    np.testing.assert_array_equal(got, (samples - samples.mean())[start:start + 4000])


@pytest.mark.parametrize("frames", [1, 2, 700])
def test_a_noise_file_too_short_to_be_noise_is_refused(tmp_path, frames):
    folder = tmp_path / "noise"
    folder.mkdir()
    sf.write(folder / "ok.wav", 0.1 * np.random.default_rng(0).standard_normal(8000), 8000)
    sf.write(folder / "blip.wav", np.array([0.5, -0.5, 0.3][:frames] * (frames // 3 + 1))[:frames],
             8000)
    with pytest.raises(UserError) as caught:
        load_noise_bank(str(folder))
    line = str(caught.value)
    assert "blip.wav" in line and "0.1 s" in line and "\n" not in line


def test_a_short_file_on_the_command_line_is_one_line(tmp_path, capsys):
    from propsim.cli import main

    folder = tmp_path / "noise"
    folder.mkdir()
    sf.write(folder / "two.wav", np.array([0.5, -0.5]), 16000)
    assert main(["generate", "quad_a", "--out", str(tmp_path / "d"), "--clips-per-cell", "1",
                 "--duration", "0.5", "--noise", str(folder)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "two.wav" in err[0]
    assert not (tmp_path / "d" / "manifest.csv").exists()


def test_a_long_file_in_a_users_folder_is_scanned_in_blocks(tmp_path, monkeypatch):
    from propsim.datasets import noise_bank

    folder = tmp_path / "noise"
    folder.mkdir()
    sf.write(folder / "long.wav", 0.1 * np.random.default_rng(0).standard_normal(8000 * 5), 8000)
    monkeypatch.setattr(noise_bank, "LONG_S", 1.0)
    monkeypatch.setattr(noise_bank, "read_audio", None)  # never read whole
    bank = load_noise_bank(str(folder))
    assert bank.files == ("long.wav",) and bank.durations_s == (5.0,)
