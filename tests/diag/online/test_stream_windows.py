"""diag/online/stream_windows.py: detector windows of the target twin, labelled faulty only
after a break."""

import json

import numpy as np
import pytest

from diag.cli import main
from diag.core.data import load_dataset
from diag.online.stream_windows import make_stream_dataset
from propsim.io.audio import read_audio
from propsim.io.errors import UserError
from propsim.physics.synth import render


@pytest.fixture(scope="module")
def windows(tmp_path_factory):
    out = tmp_path_factory.mktemp("stream") / "quad_b_windows"
    return make_stream_dataset("quad_b", out, clips_per_class=3, clip_s=0.4, seed=3,
                               broken_range_s=(0.1, 0.3))


@pytest.mark.slow
def test_folder_is_a_dataset_with_balanced_labels(windows):
    data = load_dataset(windows)
    labels = [c.label for c in data.clips]
    assert labels.count("healthy") == 3 and labels.count("faulty") == 3
    assert (windows / "dataset.yaml").is_file()


def test_break_inside_every_faulty_window_and_none_in_healthy(windows):
    import csv
    rows = list(csv.DictReader(open(windows / "manifest.csv")))
    for row in rows:
        samples, rate = read_audio(windows / row["path"])
        assert len(samples) == round(0.4 * rate) and float(row["duration_s"]) == pytest.approx(0.4)
        start, recipe = float(row["excerpt_start_s"]), json.loads(row["recipe"])
        assert recipe["rpm_profile"] is not None  # the thrust moves, as in a flight
        if row["label"] == "healthy":
            assert recipe["fault"] is None and row["condition"] == "healthy"
        else:
            broken = start + 0.4 - recipe["fault"]["onset_s"]  # seconds of broken audio heard
            assert 0.1 - 1e-6 <= broken <= 0.3 + 1e-6


def test_clip_rerenders_from_its_row(windows):
    import csv
    row = next(r for r in csv.DictReader(open(windows / "manifest.csv")) if r["label"] == "faulty")
    samples, rate = read_audio(windows / row["path"])
    first = round(float(row["excerpt_start_s"]) * rate)
    again = render(json.loads(row["recipe"]))[first:first + len(samples)]
    np.testing.assert_allclose(samples, again, atol=1e-7)


def test_bad_input(tmp_path, windows, capsys):
    with pytest.raises(UserError, match="clips_per_class"):
        make_stream_dataset("quad_b", tmp_path / "x", clips_per_class=0)
    with pytest.raises(UserError, match="already holds"):
        make_stream_dataset("quad_b", windows, clips_per_class=1)
    assert main(["stream-windows", "no_such_airframe", "--out", str(tmp_path / "y")]) == 2
    assert "no such file" in capsys.readouterr().err


@pytest.mark.slow
def test_finetune_stream_keeps_classes_and_trains_on_windows(pretrained, tmp_path):
    from diag.core.model_file import load_model
    from diag.online.stream_windows import finetune_stream

    model, _ = pretrained
    out = tmp_path / "stream.pt"
    r = finetune_stream(model, "quad_b", out, tmp_path / "windows", clips_per_class=4,
                        val_per_class=1, epochs=1, min_epoch_clips=8, progress=False)
    assert r["metrics"]["n_train"] == 6 and r["metrics"]["n_val"] == 2
    loaded = load_model(out)
    assert loaded.classes == load_model(model).classes
    assert loaded.train_config["new_head"] is False
    with pytest.raises(UserError, match="val_per_class"):
        finetune_stream(model, "quad_b", out, tmp_path / "windows", clips_per_class=2,
                        val_per_class=2)


def test_rendering_windows_shows_a_bar_only_where_asked_or_on_a_terminal(tmp_path, capsys,
                                                                         monkeypatch):
    monkeypatch.delenv("PROPDIAG_QUIET", raising=False)  # the test session's silence
    make_stream_dataset("quad_b", tmp_path / "shown", clips_per_class=1, clip_s=0.2,
                        progress=True)
    err = capsys.readouterr().err
    assert "stream windows" in err and "2/2" in err, err
    make_stream_dataset("quad_b", tmp_path / "quiet", clips_per_class=1, clip_s=0.2)
    assert "stream windows" not in capsys.readouterr().err  # not a terminal: no bar


def test_finetune_on_stream_windows_leaves_the_bars_to_the_terminal(untrained, tmp_path,
                                                                    monkeypatch):
    """diag stream-windows --finetune used to turn every bar off; now the render and the
    training both get the terminal's default (None), or what the caller asks."""
    from diag.core import train
    from diag.online import stream_windows

    asked = {}

    def render(*args, progress=None):
        asked["render"] = progress
        (tmp_path / "d").mkdir(exist_ok=True)

    def tune(model_file, data_dir, shots, out, cfg):
        asked["train"] = cfg.progress
        return {"model": str(out), "metrics": {}}

    monkeypatch.setattr(stream_windows, "make_stream_dataset", render)
    monkeypatch.setattr(train, "finetune", tune)
    assert main(["stream-windows", "quad_b", "--out", str(tmp_path / "d"), "--clips-per-class",
                 "10", "--finetune", str(untrained), "--model-out",
                 str(tmp_path / "m.pt")]) == 0
    assert asked == {"render": None, "train": None}
    stream_windows.finetune_stream(untrained, "quad_b", tmp_path / "n.pt", tmp_path / "e", 10,
                                   1, progress=True)
    assert asked == {"render": True, "train": True}
