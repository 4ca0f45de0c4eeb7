"""`diag enroll`: a drone's healthy flights become its own detector, which the other commands
take as they are; bad input is one line and nothing written."""

import json

import numpy as np
import pytest
import soundfile as sf
import torch

from diag.cli import main
from diag.core.features import spectrogram
from diag.core.model_file import load_model
from diag.online.detector_file import read_detector_file
from tests.diag.enrolment.conftest import FS, predicted


def _enrol(capsys, flights, out, *extra):
    code = main(["enroll", str(flights["enrol"]), "--out", str(out), "--noise", "synthetic",
                 "--json", *extra])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    return json.loads(captured.out)


@pytest.mark.slow
def test_enrolment_writes_the_detector_its_alarm_and_its_report(enrolled):
    folder = enrolled.parent
    assert sorted(p.name for p in folder.iterdir()) == [
        "my_drone.detector.json", "my_drone.enrolment.md", "my_drone.enrolment.png",
        "my_drone.pt"]
    loaded = load_model(enrolled)
    assert loaded.name == "enrolled" and loaded.classes == ["healthy", "faulty"]
    assert loaded.metrics["enrolled_s"] == pytest.approx(30.0, abs=0.5)
    record = read_detector_file(enrolled)
    assert record["calibrated_by"] == "diag enroll" and record["threshold"] >= 10
    report = (folder / "my_drone.enrolment.md").read_text()
    assert "## The threshold" in report and "## Faulty stand-ins" in report


@pytest.mark.slow
def test_the_enrolled_drone_judges_its_later_flights(enrolled, flights, capsys):
    files = [str(flights[k]) for k in ("healthy_a", "healthy_b", "broken_a", "broken_b")]
    assert main(["predict", "--model", str(enrolled), "--json", *files]) == 0
    p = [row["p_faulty"] for row in json.loads(capsys.readouterr().out)]
    assert max(p[:2]) < 0.5  # later healthy flights, in other rooms: below the threshold
    assert min(p[2:]) > 2 * max(p[:2])  # the broken ones well above them


@pytest.mark.slow
def test_p_faulty_is_one_half_exactly_at_the_enrolled_threshold(enrolled, flights):
    model = load_model(enrolled).model
    x, _ = sf.read(flights["healthy_a"], dtype="float32")
    spec = spectrogram(x[:FS], load_model(enrolled).features)[None]
    with torch.inference_mode():
        model.threshold.copy_(model.score(spec)[0])
        p = model(spec).softmax(dim=1)[0, 1]
    assert float(p) == pytest.approx(0.5, abs=1e-6)


@pytest.mark.slow
def test_enrolment_is_deterministic_under_its_seed(flights, enrolled, tmp_path, capsys):
    again = _enrol(capsys, flights, tmp_path / "again.pt")
    other = _enrol(capsys, flights, tmp_path / "other.pt", "--seed", "1")
    first, second = load_model(enrolled).model, load_model(again["model"]).model
    third = load_model(other["model"]).model
    assert all(torch.equal(a, b) for a, b in zip(first.state_dict().values(),
                                                  second.state_dict().values()))
    assert not torch.equal(first.centre, third.centre)  # other noise copies


@pytest.mark.slow
def test_the_streaming_detector_stays_quiet_on_a_healthy_flight(enrolled, flights, capsys):
    assert main(["watch", "--model", str(enrolled), str(flights["healthy_a"])]) == 0
    out = capsys.readouterr().out
    assert "no alarm" in out and "calibrated by diag enroll" in out


@pytest.mark.slow
def test_an_enrolled_detector_is_not_fine_tuned(enrolled, flights, tmp_path, capsys):
    code = main(["finetune", "--model", str(enrolled), "--data", str(tmp_path),
                 "--out", str(tmp_path / "x.pt")])
    assert code == 2 and not (tmp_path / "x.pt").exists()


def test_too_little_audio_is_refused_saying_how_much_is_needed(tmp_path, capsys):
    short = tmp_path / "short.wav"
    sf.write(short, 0.1 * np.sin(2 * np.pi * 200 * np.arange(3 * FS) / FS), FS)
    code = main(["enroll", str(short), "--out", str(tmp_path / "m.pt")])
    err = capsys.readouterr().err
    assert code == 2 and "at least 10 s" in err and "3.0 s of audio" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["short.wav"]


def test_silence_is_refused_as_no_rotor_heard(silent, tmp_path, capsys):
    code = main(["enroll", str(silent), "--out", str(tmp_path / "m.pt")])
    err = capsys.readouterr().err
    assert code == 2 and "0.0 s with a rotor heard in 20.0 s" in err
    assert not (tmp_path / "m.pt").exists()


@pytest.mark.parametrize("args, says", [
    (["--false-alarms", "60%"], "false-alarms: a rate above 0 and below 50%"),
    (["--false-alarms", "often"], "a rate such as 1% or 0.01"),
    (["--blades", "0"], "blades: 1 to 8"),
    (["--noise-snr", "20,5"], "noise-snr: expected LO <= HI"),
])
def test_bad_options_are_one_line(silent, tmp_path, capsys, args, says):
    code = main(["enroll", str(silent), "--out", str(tmp_path / "m.pt"), *args])
    err = capsys.readouterr().err
    assert code == 2 and says in err and len(err.strip().splitlines()) == 1


def test_a_folder_without_audio_is_refused(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("no audio")
    code = main(["enroll", str(tmp_path), "--out", str(tmp_path / "m.pt")])
    assert code == 2 and "holds no audio files" in capsys.readouterr().err


@pytest.mark.slow
def test_the_export_judges_as_the_model_does(enrolled, flights, tmp_path, capsys):
    pytest.importorskip("onnxruntime")
    exported = tmp_path / "my_drone.onnx"
    assert main(["export", "--model", str(enrolled), "--out", str(exported)]) == 0
    assert (tmp_path / "my_drone.onnx.detector.json").is_file()  # its own, beside the .pt's
    files = [flights[k] for k in ("healthy_a", "broken_a")]  # 3 s: several windows each
    assert np.allclose(predicted(capsys, enrolled, files), predicted(capsys, exported, files),
                       atol=1e-4)


def test_a_second_enrolment_into_the_same_folder_at_once_is_refused(silent, tmp_path, capsys):
    from propsim.io.lock import exclusive_lock

    with exclusive_lock(tmp_path, str(tmp_path)):
        code = main(["enroll", str(silent), "--out", str(tmp_path / "m.pt")])
    assert code == 2 and "another run is writing this folder" in capsys.readouterr().err


@pytest.mark.slow
def test_one_long_recording_is_enrolled_without_the_distance_and_cautioned(flights, tmp_path,
                                                                           capsys):
    """One file of 15 s: its folds are stretches of one flight, so the distance (whose spread
    would be that flight's alone) weighs nothing, and both the command and the report say so."""
    one = tmp_path / "one_flight.wav"
    sf.write(one, np.concatenate([sf.read(flights["enrol"] / f"flight_{i}.wav")[0]
                                  for i in range(3)]), FS, subtype="FLOAT")
    out = tmp_path / "one.pt"
    assert main(["enroll", str(one), "--out", str(out), "--noise", "synthetic"]) == 0
    said = capsys.readouterr().out
    assert "caution: one flight enrolled" in said
    model = load_model(out).model
    assert model.term_weight.tolist() == [0.0, 1.0, 1.0]
    assert "one flight enrolled" in (tmp_path / "one.enrolment.md").read_text()
    x, _ = sf.read(flights["healthy_a"], dtype="float32")
    spec = spectrogram(x[:FS], load_model(out).features)[None]
    with torch.inference_mode():  # the score is the weighted sum the buffers say
        units = model.in_healthy_units(model.scores(spec))[0]
        assert float(model.score(spec)[0]) == pytest.approx(float(units[1] + units[2]),
                                                            abs=1e-5)


def test_a_detector_enrolled_by_an_older_propdiag_asks_to_enrol_again(tmp_path):
    """Its two-term buffers do not fit today's three terms: one line that says what to do."""
    from diag.core.model_file import save_model
    from diag.core.models import EnrolledDetector
    from diag.core.shipped_model import shipped_model_path
    from propsim.io.errors import UserError

    trunk = load_model(shipped_model_path())
    detector = EnrolledDetector(dict(trunk.model.kwargs), 256, 32)
    path = save_model(tmp_path / "old.pt", detector, "enrolled", trunk.features,
                      ["healthy", "faulty"])
    record = torch.load(path, weights_only=False)
    for name in ("direction", "offset", "term_centre", "term_scale", "term_weight"):
        del record["state_dict"][name]
    torch.save(record, path)
    with pytest.raises(UserError, match="older propdiag.*enrol the drone again"):
        load_model(path)


@pytest.mark.slow
def test_one_file_of_two_flights_with_silence_between_is_two_flights(flights, tmp_path,
                                                                      capsys):
    """The drone landed for 6 s between two flights in one file: two flights, each judged by
    a fit on the other, so the distance stays and nothing is cautioned."""
    parts = [sf.read(flights["enrol"] / f"flight_{i}.wav")[0] for i in range(2)]
    one = tmp_path / "two_flights.wav"
    sf.write(one, np.concatenate([parts[0], np.zeros(6 * FS), parts[1]]), FS, subtype="FLOAT")
    out = tmp_path / "two.pt"
    assert main(["enroll", str(one), "--out", str(out), "--noise", "synthetic"]) == 0
    assert "caution" not in capsys.readouterr().out
    assert load_model(out).model.term_weight.tolist() == [1.0, 1.0, 1.0]
    report = (tmp_path / "two.enrolment.md").read_text()
    assert "| two_flights.wav | 16.0 |" in report and "| 2 |" in report
    assert "Caution" not in report
