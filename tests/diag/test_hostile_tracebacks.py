"""Class 10: tampered model files, full disks, NaN flags: one line each, exit 2."""

import numpy as np
import pytest
import soundfile as sf
import torch

from diag.cli import main
from tests.propsim.hostile import refused


def _tampered(untrained, tmp_path, change):
    record = torch.load(untrained, weights_only=True)
    change(record)
    path = tmp_path / "t.pt"
    torch.save(record, path)
    return path


@pytest.mark.parametrize("change, match", [
    (lambda r: r.update(format_version="1"), "format_version"),
    (lambda r: r.update(features=[1, 2]), "features"),
    (lambda r: r["features"].update(n_fft="2048"), "n_fft"),
    (lambda r: r.update(classes=["ok", "faulty"]), "healthy"),
    (lambda r: r.update(classes=["healthy", "prop_a", "prop_b"]), "head of 2"),
    (lambda r: r["model_kwargs"].update(n_classes=10**9), "out of range"),
    (lambda r: r["model_kwargs"].update(channels=[8, 16, 32, 64, 4096]), "weights do not fit"),
    (lambda r: r.update(state_dict=[]), "state_dict"),
])
def test_tampered_model_fields(untrained, tmp_path, capsys, change, match):
    wav = tmp_path / "x.wav"
    sf.write(wav, np.random.default_rng(0).standard_normal(16000 * 2).astype(np.float32), 16000)
    refused(capsys, main, ["predict", "--model", _tampered(untrained, tmp_path, change), wav],
            match)


@pytest.mark.parametrize("flag", ["--hop-s", "--window-s", "--threshold"])
@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
def test_nan_flags(untrained, tmp_path, capsys, flag, value):
    refused(capsys, main, ["watch", "--model", untrained, tmp_path / "x.wav", f"{flag}={value}"],
            "finite")


def test_a_full_disk_is_one_line(monkeypatch, tmp_path, capsys):
    import propsim.io.files as files

    def full(*args, **kwargs):
        raise OSError(28, "No space left on device", str(tmp_path / "x"))

    monkeypatch.setattr(files.tempfile, "mkstemp", full)
    from propsim.cli import main as propsim_main
    refused(capsys, propsim_main, ["render", "quad_b", "--condition", "healthy", "--thrust",
                                   "low", "--duration", "0.2", "--out", tmp_path / "x.wav"],
            "No space left")


@pytest.mark.slow
def test_an_unwritable_plot_names_the_plot_not_its_temporary_file(untrained, tmp_path, capsys):
    t = np.arange(int(1.5 * 16000)) / 16000
    rng = np.random.default_rng(0)
    tones = sum(0.1 * np.sin(2 * np.pi * f * t) for f in (160, 320, 480))  # a rotor is heard
    flight = tmp_path / "flight.wav"
    sf.write(flight, (tones + 0.01 * rng.standard_normal(len(t))).astype(np.float32), 16000)
    plots = tmp_path / "plots"
    (plots / "watch.png" / "in_the_way").mkdir(parents=True)  # the rename into place fails
    err = refused(capsys, main, ["watch", "--model", untrained, flight, "--plots", plots],
                  f"{plots / 'watch.png'}: ")
    assert ".part" not in err
    assert not [p for p in plots.iterdir() if p.name.endswith(".part")]


@pytest.mark.parametrize("window_s", ["1", float("nan"), -1.0, True])
def test_a_tampered_training_window_is_one_line_in_watch(untrained, tmp_path, capsys, window_s):
    model = _tampered(untrained, tmp_path, lambda r: r.update(train_config={"window_s": window_s}))
    refused(capsys, main, ["watch", "--model", model, tmp_path / "x.wav"], "train_config window_s")
