"""Issue 25, outputs and training: a model file is the same bytes for the same model (its
SHA-256 keeps its detector file); pretrain and finetune refuse a disk that cannot hold the
model file (or the stream windows) before any training; the noise copies have a progress bar
like the feature cache's; a training window is bounded."""

import hashlib
import math

import numpy as np
import pytest
import soundfile as sf
import torch

import diag.core.model_file as model_file
import diag.core.noise_copies as noise_copies
import diag.core.train as train
from diag.cli import main
from diag.core.data import load_dataset
from diag.core.feature_settings import MAX_WINDOW_S
from diag.core.features import FeatureSettings
from diag.core.model_file import load_model, save_model
from diag.core.models import build_model
from diag.core.train import FeatureCache, TrainConfig, finetune_config
from propsim.datasets.airframe import AIRFRAMES
from propsim.datasets.noise_bank import noise_mix
from propsim.io import limits
from propsim.io.errors import UserError


def sha256(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


# 1. byte-reproducible model files


def test_the_same_model_saved_under_two_names_is_the_same_bytes(tmp_path):
    (tmp_path / "other").mkdir()
    paths = [tmp_path / "a.pt", tmp_path / "other" / "retrained_model.pt"]
    for path in paths:
        torch.manual_seed(0)  # an identical retrain: a model built afresh from the same seed
        save_model(path, build_model("propnet").eval(), "propnet", FeatureSettings(),
                   ["healthy", "faulty"], {"seed": 0}, {"val_loss": 0.5})
    assert sha256(paths[0]) == sha256(paths[1])
    assert load_model(paths[1]).classes == ["healthy", "faulty"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.pt", "other"]  # no .part left


def test_saving_again_over_the_same_file_keeps_its_bytes(untrained, tmp_path):
    model = load_model(untrained)
    out = tmp_path / "m.pt"
    save_model(out, model.model, model.name, model.features, model.classes)
    first = sha256(out)
    save_model(out, model.model, model.name, model.features, model.classes)
    assert sha256(out) == first


# 2. the disk checked before training


@pytest.fixture
def no_training(monkeypatch):
    """Training itself fails the test: the refusal must come before it."""
    def fit(*args, **kwargs):
        raise AssertionError("training started")
    monkeypatch.setattr(train, "fit", fit)


def test_finetune_on_a_full_disk_is_refused_before_training(untrained, quad_b, tmp_path,
                                                            capsys, monkeypatch, no_training):
    monkeypatch.setattr(limits, "free_disk_bytes", lambda path: 1000.0)
    out = tmp_path / "b.pt"
    assert main(["finetune", "--model", str(untrained), "--data", str(quad_b), "--shots", "2",
                 "--out", str(out), "--epochs", "1"]) == 2
    line = one_error_line(capsys)
    assert str(out) in line and "model file" in line and "free" in line
    assert list(tmp_path.iterdir()) == []


def test_finetune_on_every_clip_on_a_full_disk_is_refused_too(untrained, quad_b, tmp_path,
                                                              capsys, monkeypatch, no_training):
    monkeypatch.setattr(limits, "free_disk_bytes", lambda path: 1000.0)
    out = tmp_path / "b.pt"
    assert main(["finetune", "--model", str(untrained), "--data", str(quad_b),
                 "--out", str(out), "--epochs", "1"]) == 2
    assert str(out) in one_error_line(capsys)
    assert not out.exists()


def test_pretrain_on_a_full_disk_is_refused_before_training(quad_a, tmp_path, capsys,
                                                            monkeypatch, no_training):
    monkeypatch.setattr(limits, "free_disk_bytes", lambda path: 1000.0)
    out = tmp_path / "m.pt"
    assert main(["pretrain", "--data", str(quad_a), "--out", str(out), "--epochs", "1"]) == 2
    line = one_error_line(capsys)
    assert str(out) in line and "model file" in line
    assert not out.exists()


def test_a_disk_that_cannot_hold_the_stream_windows_is_refused_before_training(
        untrained, quad_b, tmp_path, capsys, monkeypatch, no_training):
    windows = tmp_path / "windows"
    monkeypatch.setattr(limits, "free_disk_bytes",
                        lambda path: 1e6 if str(path).startswith(str(windows)) else 1e12)
    assert main(["finetune", "--model", str(untrained), "--data", str(quad_b), "--shots", "2",
                 "--out", str(tmp_path / "b.pt"), "--epochs", "1",
                 "--stream-windows", str(AIRFRAMES / "quad_b.yaml"), "--stream-clips", "300",
                 "--stream-data", str(windows)]) == 2
    line = one_error_line(capsys)
    assert str(windows) in line and "600 stream windows" in line and "--stream-clips" in line
    assert list(tmp_path.iterdir()) == []


def test_the_model_file_estimate_covers_the_file_written(untrained, tmp_path):
    loaded = load_model(untrained)
    assert model_file.model_file_bytes(loaded.model) >= untrained.stat().st_size


def test_room_enough_passes(untrained, tmp_path):
    model_file.check_room_for_model(tmp_path / "m.pt", load_model(untrained).model)


# 3. progress while the noise copies are made


@pytest.fixture
def bars(monkeypatch):
    """Every tqdm bar the noise copies make: its ``disable`` value."""
    made = []

    def recording_tqdm(iterable, **kwargs):
        made.append(kwargs)
        return iterable
    monkeypatch.setattr(noise_copies, "tqdm", recording_tqdm)
    return made


@pytest.mark.parametrize("progress, quiet, disable", [
    (None, None, None),  # tqdm's None: a bar on a terminal only
    (True, None, False), (False, None, True), (True, "1", True), (None, "1", True)])
def test_the_noise_copies_have_a_bar_as_the_cache_asks(quad_b, tmp_path, monkeypatch, bars,
                                                       progress, quiet, disable):
    if quiet is None:
        monkeypatch.delenv("PROPDIAG_QUIET", raising=False)
    else:
        monkeypatch.setenv("PROPDIAG_QUIET", quiet)
    sf.write(tmp_path / "hum.wav", 0.3 * np.sin(np.arange(32000) / 5.0), 16000)
    data = load_dataset(quad_b)
    clips = data.subset(data.clips[:2])
    cache = FeatureCache(FeatureSettings(), progress)
    mixed = noise_copies.with_noise_copies(clips, cache, noise_mix(str(tmp_path), (0.0, 0.0)),
                                           1, seed=0)
    assert len(mixed) == 4
    assert [(b["desc"], b["disable"]) for b in bars] == [("noise copies", disable)]


# 4. the training window bounded


@pytest.mark.parametrize("window_s", [1e6, MAX_WINDOW_S * 1.01, 0, -1.0, math.nan, math.inf,
                                      True, "1"])
def test_a_training_window_out_of_bounds_is_refused_when_configured(window_s):
    with pytest.raises(UserError, match="training config: window_s: seconds > 0 and at most 60"):
        TrainConfig(window_s=window_s)
    with pytest.raises(UserError, match="window_s"):
        finetune_config(window_s=window_s)
    with pytest.raises(UserError, match="window_s"):
        TrainConfig.from_dict({"window_s": window_s})


def test_a_training_window_within_bounds_is_kept():
    assert TrainConfig(window_s=MAX_WINDOW_S).window_s == MAX_WINDOW_S
    assert TrainConfig(window_s=2).window_s == 2
