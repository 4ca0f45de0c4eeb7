import csv
import json

import numpy as np
import pytest
import soundfile as sf

from propsim.cli import main as propsim_main
from propsim.datasets.dataset import generate
from propsim.datasets.noise_bank import NoiseMix, load_noise_bank, parse_snr_range
from propsim.io.errors import UserError
from propsim.physics.noise_mix import SYNTHETIC, mix_noise
from propsim.physics.synth import render


@pytest.fixture
def noise_folder(tmp_path):
    """A user's folder of noise: two files of coloured hiss and a hum, made here (no real data)."""
    folder = tmp_path / "my_noise"
    (folder / "sub").mkdir(parents=True)
    rng = np.random.default_rng(0)
    sf.write(folder / "hiss.wav", 0.1 * rng.standard_normal(22050), 22050)
    t = np.arange(8000) / 8000
    sf.write(folder / "sub" / "hum.flac", 0.2 * np.sin(2 * np.pi * 50 * t), 8000)
    return folder


def _rows(folder):
    with open(folder / "manifest.csv", newline="") as handle:
        return list(csv.DictReader(handle))


def test_mixed_clips_rerender_from_their_recipe(quad_a, noise_folder, tmp_path):
    out = generate(quad_a, tmp_path / "d", {"healthy": 1, "prop_a": 1}, 0.5, seed=4,
                   noise=NoiseMix(load_noise_bank(str(noise_folder)), (0.0, 5.0)),
                   progress=False)
    rows = _rows(out)
    assert {r["noise_file"] for r in rows} <= {"hiss.wav", "sub/hum.flac"}
    for row in rows:
        recipe = json.loads(row["recipe"])
        assert 0.0 <= recipe["noise_mix"]["snr_db"] <= 5.0
        assert float(row["noise_snr_db"]) == pytest.approx(recipe["noise_mix"]["snr_db"], abs=1e-3)
        stored, _ = sf.read(out / row["path"], dtype="float32")
        assert np.array_equal(render(recipe), stored)


def test_the_noise_changes_the_clip_and_is_absent_without_a_bank(quad_a, noise_folder, tmp_path):
    plain = generate(quad_a, tmp_path / "plain", {"healthy": 1}, 0.5, seed=4, progress=False)
    mixed = generate(quad_a, tmp_path / "mixed", {"healthy": 1}, 0.5, seed=4, progress=False,
                     noise=NoiseMix(load_noise_bank(str(noise_folder)), (-5.0, -5.0)))
    for a, b in zip(_rows(plain), _rows(mixed)):
        assert "noise_mix" not in json.loads(a["recipe"]) and a["noise_file"] == ""
        x, _ = sf.read(plain / a["path"])
        y, _ = sf.read(mixed / b["path"])
        assert np.abs(x - y).max() > 0.01


def test_healthy_and_faulty_clips_of_one_seed_hear_the_same_noise(quad_a, noise_folder):
    from propsim.datasets.recipe import sample_recipe

    mix = NoiseMix(load_noise_bank(str(noise_folder)))
    a = sample_recipe(quad_a, "healthy", "medium", 11, 0.5, noise=mix)["noise_mix"]
    b = sample_recipe(quad_a, "chipped_tip", "medium", 11, 0.5, noise=mix)["noise_mix"]
    assert a == b


@pytest.mark.parametrize("snr_db", [-6.0, 0.0, 12.0])
def test_noise_sits_at_the_drawn_snr(noise_folder, snr_db):
    bank = load_noise_bank(str(noise_folder))
    step = {"bank": bank.root, "file": "hiss.wav", "offset_s": 0.2, "snr_db": snr_db}
    drone = np.sin(2 * np.pi * 150 * np.arange(16000) / 16000)
    added = mix_noise(drone, step, 16000) - drone
    ratio = 20 * np.log10(np.sqrt(np.mean(drone**2)) / np.sqrt(np.mean(added**2)))
    assert ratio == pytest.approx(snr_db, abs=0.01)


def test_a_short_file_is_looped_to_the_clip(noise_folder):
    bank = load_noise_bank(str(noise_folder))
    step = {"bank": bank.root, "file": "sub/hum.flac", "offset_s": 0.5, "snr_db": 0.0}
    added = mix_noise(np.ones(48000) * 0.1, step, 16000) - 0.1  # 3 s of a 1 s file
    assert np.sqrt(np.mean(added[-16000:] ** 2)) > 0.05


def test_synthetic_bank_mixes_distractors_at_the_snr(quad_a):
    from propsim.datasets.recipe import sample_recipe

    recipe = sample_recipe(quad_a, "healthy", "low", 2, 0.5,
                           noise=NoiseMix(load_noise_bank(SYNTHETIC), (3.0, 3.0)))
    assert recipe["noise_mix"]["bank"] == SYNTHETIC
    assert np.array_equal(render(recipe), render(recipe))


def test_without_shared_data_a_built_in_bank_falls_back_in_one_line(tmp_path, monkeypatch,
                                                                    capsys):
    monkeypatch.setenv("PROPDIAG_REALDATA", str(tmp_path))
    bank = load_noise_bank("esc50-train")
    assert bank.synthetic
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "synthetic distractors" in err[0]


def test_esc50_folds_stay_apart(realdata, monkeypatch):
    monkeypatch.setenv("PROPDIAG_REALDATA", str(realdata))
    with open(realdata / "esc50" / "labels.csv", newline="") as handle:
        fold = {f"esc50/{r['path']}": r["fold"] for r in csv.DictReader(handle)}
    train, test = load_noise_bank("esc50-train"), load_noise_bank("esc50-test")
    assert {fold[f] for f in train.files} == {"1", "2", "3"}
    assert {fold[f] for f in test.files} == {"4"}
    real = load_noise_bank("real")
    assert set(train.files) < set(real.files)
    assert not any(f.startswith("esc50") and fold[f] == "4" for f in real.files)


def test_empty_silent_or_unreadable_folders_are_refused(tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(UserError, match="no audio files"):
        load_noise_bank(str(empty))
    silent = tmp_path / "silent"
    silent.mkdir()
    sf.write(silent / "zero.wav", np.zeros(1000), 16000)
    with pytest.raises(UserError, match="silent"):
        load_noise_bank(str(silent))
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "bad.wav").write_bytes(b"not audio at all")
    with pytest.raises(UserError, match="bad.wav"):
        load_noise_bank(str(broken))
    with pytest.raises(UserError, match="must be a folder"):
        load_noise_bank(str(tmp_path / "absent"))


@pytest.mark.parametrize("text", ["5", "a,b", "10,0", "1,2,3", "nan,1"])
def test_a_snr_range_that_is_not_a_range_is_refused(text):
    with pytest.raises(UserError, match="noise-snr"):
        parse_snr_range(text)


def test_cli_refuses_bad_noise_in_one_line_and_writes_nothing(tmp_path, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    out = tmp_path / "out"
    assert propsim_main(["generate", "quad_a", "--out", str(out), "--noise", str(empty)]) == 2
    assert propsim_main(["generate", "quad_a", "--out", str(out), "--noise", "synthetic",
                         "--noise-snr", "9,1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "no audio files" in err[0] and "noise-snr" in err[1]
    assert not out.exists()
