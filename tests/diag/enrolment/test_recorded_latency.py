"""`diag latency --recordings`: flights glued from a drone's own held-out recordings, each used
once, some broken at a drawn onset, judged by the model's own detector.json."""

import json
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from diag.cli import main
from diag.enrolment.recorded_flights import (
    ONSET_WINDOW,
    HeldOut,
    break_flight,
    flight_audio,
    plan_flights,
    read_held_out,
)
from diag.enrolment.recorded_latency import alarm_hops
from diag.enrolment.stand_ins import base_airframe
from diag.online.rules import Cusum
from tests.diag.enrolment.conftest import FS, render_flight


def _tones(path, seconds, bpf=180.0, level=0.1, seed=0):
    """A rotor-like recording: blade-pass harmonics over a little noise."""
    t = np.arange(int(seconds * FS)) / FS
    x = sum(level / h * np.sin(2 * np.pi * h * bpf * t) for h in range(1, 6))
    x = x + 0.002 * np.random.default_rng(seed).standard_normal(len(t))
    sf.write(path, x.astype(np.float32), FS, subtype="FLOAT")
    return path


def _held(lengths_s, heard=True):
    return [HeldOut(f"r{i}.wav", int(s * FS), heard, 180.0) for i, s in enumerate(lengths_s)]


def test_each_recording_plays_once_and_the_joins_are_counted_as_seams():
    recordings = _held([3, 4, 2, 5, 3, 3, 4, 2, 6])
    flights = plan_flights(recordings, FS, 8.0, seed=1, broken_share=0.5)
    played = [p for f in flights for p in f.paths]
    assert sorted(played) == sorted(r.path for r in recordings)  # every one, none twice
    by_path = {r.path: r.n_samples for r in recordings}
    for f in flights:
        assert f.n_samples == sum(by_path[p] for p in f.paths)  # no audio looped in
        assert len(f.seams) == len(f.paths) - 1
        assert f.n_samples >= 8 * FS
    assert sum(f.onset_s is not None for f in flights) == round(0.5 * len(flights))
    again = plan_flights(recordings, FS, 8.0, seed=1, broken_share=0.5)
    assert again == flights  # the seed decides the order and the breaks
    assert plan_flights(recordings, FS, 8.0, seed=2, broken_share=0.5) != flights


def test_a_long_recording_is_a_flight_alone_and_breaks_come_after_a_warm_up():
    recordings = _held([70, 20, 25, 30])
    flights = plan_flights(recordings, FS, 60.0, seed=0, broken_share=1.0)
    alone = [f for f in flights if len(f.paths) == 1]
    assert [f.paths for f in alone] == [("r0.wav",)] and len(flights) == 2
    for f in flights:
        seconds = f.n_samples / FS
        assert ONSET_WINDOW[0] * seconds <= f.onset_s <= ONSET_WINDOW[1] * seconds
        assert f.kind in ("prop_a", "prop_b")


def test_recordings_with_no_rotor_heard_are_left_out_and_too_little_audio_is_refused():
    from propsim.io.errors import UserError

    recordings = _held([5, 5]) + _held([30], heard=False)
    with pytest.raises(UserError, match=r"10\.0 s of audio with a rotor heard in 3 "
                                         r"recording\(s\) \(1 with none heard\); one flight of "
                                         r"60 s at least"):
        plan_flights(recordings, FS, 60.0, seed=0, broken_share=0.5)


def test_a_flight_is_its_recordings_joined_and_a_break_is_spliced_on_after_its_onset(tmp_path):
    from diag.core.feature_settings import FeatureSettings

    for i, seconds in enumerate((2.0, 3.0, 2.5)):
        _tones(tmp_path / f"take_{i}.wav", seconds, bpf=170 + 10 * i, seed=i)
    sf.write(tmp_path / "quiet.wav", np.zeros(FS, np.float32), FS)
    recordings, read = read_held_out([tmp_path], FeatureSettings())
    assert [r.heard for r in recordings] == [False, True, True, True]
    [flight] = plan_flights(recordings, FS, 7.0, seed=0, broken_share=0.0)
    audio = flight_audio(flight, read)
    joined = np.concatenate([sf.read(p, dtype="float32")[0] for p in flight.paths])
    assert np.array_equal(audio, joined) and len(flight.seams) == 2
    broken, heard = break_flight(audio, FS, 3.0, "prop_a", 2, base_airframe(2),
                                 np.random.default_rng(0), 180.0)
    onset = 3 * FS
    assert np.array_equal(broken[:onset], audio[:onset])  # the healthy head, untouched
    assert abs(broken[onset] - audio[onset]) < 1e-3  # the added tones fade in: no click
    assert np.sqrt(np.mean((broken[onset:] - audio[onset:]) ** 2)) > 1e-3
    assert 150 * 60 / 2 < heard["heard_rpm"] < 210 * 60 / 2  # at the rpm the takes were heard at


def test_every_alarm_counts_and_the_rule_starts_afresh_after_each():
    ps = np.full(60, 0.999)  # log-odds 6.9 a hop: threshold 10 reached every second hop
    ps[:4] = np.nan  # the window filling: not judged
    assert alarm_hops(Cusum(threshold=10.0), ps) == list(range(5, 60, 2))


@pytest.mark.parametrize("extra, says", [
    (["--airframe", "quad_a"], "--airframe belong to twin flights"),
    (["--episodes", "3", "--rule", "k_of_n"], "--episodes, --rule belong to twin flights"),
    (["--calibrate-by", "rate", "--drift-by", "misses"],
     "--calibrate-by, --drift-by belong to twin flights"),
])
def test_twin_options_with_recordings_are_one_line(untrained, tmp_path, capsys, extra, says):
    code = main(["latency", "--model", str(untrained), "--recordings", str(tmp_path), *extra])
    err = capsys.readouterr().err
    assert code == 2 and says in err and len(err.strip().splitlines()) == 1


def test_neither_airframe_nor_recordings_is_one_line(untrained, capsys):
    assert main(["latency", "--model", str(untrained), "--episodes", "1"]) == 2
    err = capsys.readouterr().err
    assert "give --airframe (twin flights) or --recordings" in err
    assert len(err.strip().splitlines()) == 1


def test_too_little_audio_for_one_flight_is_one_line(untrained, tmp_path, capsys):
    _tones(tmp_path / "short.wav", 4.0)
    code = main(["latency", "--model", str(untrained), "--recordings", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2 and "4.0 s of audio with a rotor heard" in err
    assert "one flight of 60 s at least" in err and len(err.strip().splitlines()) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["short.wav"]  # nothing written


@pytest.fixture(scope="module")
def held_out(tmp_path_factory):
    """Ten later healthy flights of the enrolled drone, 4 s each, in rooms of their own."""
    root = tmp_path_factory.mktemp("held_out")
    for i in range(10):
        render_flight(root / f"later_{i}.wav", "healthy", "medium", 40 + i, 4.0)
    return root


@pytest.mark.slow
def test_the_enrolled_drone_flown_on_its_own_recordings(enrolled, held_out, capsys):
    before = Path(f"{enrolled}".replace(".pt", ".detector.json")).read_bytes()
    assert main(["latency", "--model", str(enrolled), "--recordings", str(held_out),
                 "--flight-s", "12", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert Path(f"{enrolled}".replace(".pt", ".detector.json")).read_bytes() == before
    assert r["calibrated_by"] == "diag enroll" and r["blades_from"] == "the model's enrolment"
    assert r["recordings"] == 10 and r["audio_s"] == pytest.approx(40.0)
    played = [name for f in r["flights"] for name in f["recordings"]]
    assert sorted(played) == sorted(p.name for p in held_out.iterdir())  # each once
    assert r["seams"] == sum(len(f["recordings"]) - 1 for f in r["flights"]) >= 5
    assert r["broken_flights"] == 2 and r["healthy_flights"] == 1
    assert r["false_alarms"] <= 1  # healthy later flights of the enrolled drone: few alarms
    assert r["true_alarms"] >= 1 and 0 < r["median_delay_s"] < 5
    assert r["false_alarms_per_hour_upper95"] > r["false_alarms_per_hour"] >= 0


@pytest.mark.slow
def test_the_table_says_what_the_figures_rest_on(enrolled, held_out, capsys):
    assert main(["latency", "--model", str(enrolled), "--recordings", str(held_out),
                 "--flight-s", "12"]) == 0
    out = capsys.readouterr().out
    assert "3 flights of the drone's own recordings (10 recordings, each used once)" in out
    assert "seam, not a flight" in out and "calibrated by diag enroll" in out
    assert "h of healthy real audio" in out


def _mambo():
    from tests.propsim.conftest import realdata_folder

    root = realdata_folder()
    folder = None if root is None else root / "alemadi" / "membo"
    if folder is None or not folder.is_dir():
        pytest.skip("no real Mambo recordings (../shared/realdata)")
    return sorted(p for p in folder.glob("*.wav") if not p.name.startswith("mixed_"))


@pytest.mark.slow
def test_a_mambo_enrolled_on_its_early_recordings_hears_no_alarm_on_a_later_flight(
        tmp_path, capsys):
    from diag.core.feature_settings import FeatureSettings

    files = _mambo()
    cut = len(files) * 6 // 10
    enrol, later = files[:cut], files[cut:]
    model = tmp_path / "mambo.pt"
    assert main(["enroll", *map(str, enrol), "--out", str(model)]) == 0
    recordings, read = read_held_out(later, FeatureSettings())
    flight = plan_flights(recordings, FS, 60.0, seed=0, broken_share=0.0)[0]
    glued = tmp_path / "later_flight.wav"
    sf.write(glued, flight_audio(flight, read), FS, subtype="FLOAT")
    capsys.readouterr()
    assert main(["watch", "--model", str(model), str(glued)]) == 0
    assert "no alarm" in capsys.readouterr().out
