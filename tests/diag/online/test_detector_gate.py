"""One gate for the detector file and for what diag watch says (issue 25: 7, 8, 9, 13, the
detector-file tracebacks and the misleading calibration lines).

Every detector file is read through the strict schema (propsim.io.schema) and the rules' own
bounds: a value that is the wrong type, null, nested, missing, unknown or out of range is one
line on stderr and exit status 2, naming the file and the key. Settings calibrated at another
hop are refused, never applied silently. The line names where each number of the rule came
from. An rpm log is streamed with a stated size cap, and says only what it shows.
"""

import json
import shutil
import tracemalloc

import numpy as np
import pytest
import soundfile as sf

from diag.cli import main
from diag.online import rpm_log
from diag.online.detect import StreamingDetector
from diag.online.detector_file import (
    detector_path,
    read_detector_file,
    write_detector_file,
    write_rule_file,
)
from diag.online.env import PropFaultEnv
from diag.online.rpm_log import read_rpm_log, rotor_from_log
from diag.online.rules import Cusum, KOfN, make_rule
from diag.online.watch import watch_trace
from propsim.io.errors import UserError

LATENCY = {"rule": "cusum", "threshold": 3.5, "drift": 0.25, "every_n_hops": 2,
           "window_s": 1.0, "flight_s": 30.0, "hop_s": 0.1, "airframes": ["quad_b.yaml"],
           "calibration": {"episodes": 40, "target_reached": True}}
FORCED_ALARM = ["--rule", "k_of_n", "--k", "1", "--n", "1", "--threshold", "1e-9"]


@pytest.fixture
def model(untrained, tmp_path):
    return shutil.copy(untrained, tmp_path / "mine.pt")


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    """A 3 s flight in which a blade breaks, as a WAV."""
    env = PropFaultEnv(airframes=("quad_a",), flight_s=3.0, fault_probability=1.0)
    env.reset(seed=0)
    wav = tmp_path_factory.mktemp("gate") / "flight.wav"
    sf.write(wav, env.unwrapped.flight.samples, env.sample_rate, subtype="FLOAT")
    return wav


def one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert "Traceback" not in err[0]
    return err[0]


def tampered(model, change) -> dict:
    """Write a valid file for ``model``, then replace its JSON with ``change(record)``."""
    path = write_detector_file(model, LATENCY)
    record = json.loads(path.read_text())
    changed = change(record)
    path.write_text(changed if isinstance(changed, str) else json.dumps(changed))
    return record


def edit(**keys):
    return lambda r: {**r, **keys}


def without(key):
    return lambda r: {k: v for k, v in r.items() if k != key}


# ---- 7 and the detector-file tracebacks: every key typed and bounded ----

HOSTILE = [
    (edit(threshold=1e308), "threshold"),  # never alarms
    (edit(drift=-1e300), "drift"),  # always alarms
    (edit(drift=20.0), "drift"),  # beyond the log-odds bound: never alarms
    (edit(every_n_hops=10**9), "every_n_hops"),  # never judges
    (edit(every_n_hops=1e9), "every_n_hops"),
    (edit(every_n_hops=0), "every_n_hops"),
    (edit(every_n_hops=2.5), "every_n_hops"),
    (edit(window_s=1e6), "window_s"),
    (edit(window_s=-1.0), "window_s"),
    (edit(hop_s=0.0), "hop_s"),
    (edit(threshold=None), "threshold"),  # null
    (edit(threshold="3.5"), "threshold"),  # text
    (edit(threshold=True), "threshold"),
    (edit(threshold={"value": 3.5}), "threshold"),  # nested
    (edit(threshold=[3.5]), "threshold"),
    (edit(drift=None), "drift"),
    (without("threshold"), "threshold"),  # missing
    (without("window_s"), "window_s"),
    (without("drift"), "drift"),  # a cusum rule without its drift
    (without("format"), "format"),
    (edit(colour="blue"), "colour"),  # unknown
    (edit(k=3), "k"),  # a k-of-n setting in a cusum rule
    (edit(rule="sprt"), "rule"),
    (edit(rule="k_of_n", k=True, n=5, threshold=0.5, drift=None), "k"),
    (lambda r: {**without("drift")(r), "rule": "k_of_n", "k": 3.5, "n": 5,
                "threshold": 0.5}, "k"),
    (lambda r: {**without("drift")(r), "rule": "k_of_n", "k": 3, "n": 5,
                "threshold": 1.5}, "threshold"),
    (lambda r: {**without("drift")(r), "rule": "k_of_n", "k": 3, "n": 10**9,
                "threshold": 0.5}, "k"),
    (edit(target_reached="yes"), "target_reached"),
    (edit(target_reached=1), "target_reached"),
    (edit(calibrated_on="two\nlines"), "calibrated_on"),
    (edit(calibrated_by=""), "calibrated_by"),
    (edit(model_sha256="abc"), "model_sha256"),
    (edit(format="something-else"), "format"),
    (lambda r: "[1, 2]", "top level"),
    (lambda r: json.dumps(r).replace("3.5", "NaN"), "NaN"),
    (lambda r: json.dumps(r).replace('"threshold": 3.5', '"threshold": 3.5, "threshold": 3'),
     "twice"),
    (lambda r: "[" * 100_000 + "]" * 100_000, "detector file"),  # deeper than any parser
    (lambda r: json.dumps({**r, "pad": "x" * 200_000}), "larger than"),
    (lambda r: "{not json", "not a readable detector file"),
]


@pytest.mark.parametrize("change, key", HOSTILE)
def test_a_bad_detector_file_is_one_line_naming_the_file_and_the_key(model, flight, capsys,
                                                                     change, key):
    tampered(model, change)
    assert main(["watch", "--model", str(model), str(flight)]) == 2
    line = one_error_line(capsys)
    assert str(detector_path(model)) in line and key in line


@pytest.mark.parametrize("change, key", HOSTILE[:12])
def test_the_library_refuses_the_same_files(model, change, key):
    tampered(model, change)
    with pytest.raises(UserError, match=key):
        StreamingDetector(model)


def test_files_diag_latency_and_diag_enroll_wrote_still_read(model):
    write_detector_file(model, LATENCY)
    record = read_detector_file(model)
    assert record["hop_s"] == 0.1 and record["calibrated_by"] == "diag latency"
    assert StreamingDetector(model).rule == Cusum(3.5, drift=0.25)
    # diag enroll's: its own calibrated_by, target_reached null, no hop given
    write_rule_file(model, Cusum(12.0, drift=0.0).describe(), 1, 1.0, "diag enroll",
                    "its own held-out healthy recordings", None)
    record = read_detector_file(model)
    assert record["calibrated_by"] == "diag enroll" and record["target_reached"] is None
    # a file made before the hop and calibrated_by were kept
    path = detector_path(model)
    old = {k: v for k, v in json.loads(path.read_text()).items()
           if k not in ("hop_s", "calibrated_by")}
    path.write_text(json.dumps(old))
    assert read_detector_file(model)["threshold"] == 12.0
    # a k-of-n one
    write_rule_file(model, KOfN(2, 4, 0.7).describe(), 3, 1.0, "diag latency", "flights", False)
    assert StreamingDetector(model).rule == KOfN(2, 4, 0.7)
    assert StreamingDetector(model).every_n_hops == 3


def test_a_file_that_could_not_be_read_back_is_never_written(model):
    with pytest.raises(UserError, match="every_n_hops"):
        write_detector_file(model, {**LATENCY, "every_n_hops": 10**9})
    with pytest.raises(UserError, match="calibrated_on"):
        write_rule_file(model, Cusum().describe(), 1, 1.0, "diag latency", "a\nb", True)
    assert not detector_path(model).exists()


def test_the_rules_keep_the_same_bounds_wherever_they_are_made():
    for make in (lambda: Cusum(1e308), lambda: Cusum(5.0, drift=-1e300),
                 lambda: KOfN(True, 3), lambda: KOfN(2.5, 5), lambda: KOfN(1, 10**6),
                 lambda: make_rule("cusum", "10")):
        with pytest.raises(UserError, match="rule"):
            make()
    assert Cusum(1e6).threshold == 1e6  # the largest a CUSUM may have


def test_diag_latency_refuses_an_every_n_hops_its_file_could_not_hold(capsys):
    assert main(["latency", "--model", "m.pt", "--airframe", "quad_a", "--episodes", "1",
                 "--every-n-hops", "1000000000"]) == 2
    assert "every_n_hops" in one_error_line(capsys)


# ---- 13: settings calibrated at another hop ----

def test_watch_at_another_hop_refuses_the_calibrated_settings(model, flight, capsys):
    write_detector_file(model, LATENCY)
    for hop in ("0.0001", "0.05"):
        assert main(["watch", "--model", str(model), str(flight), "--hop-s", hop]) == 2
        line = one_error_line(capsys)
        assert str(detector_path(model)) in line and "hop_s" in line and "0.1 s" in line
    # a setting of one's own is not enough: the rest would still be the file's
    assert main(["watch", "--model", str(model), str(flight), "--hop-s", "0.05",
                 "--threshold", "10"]) == 2
    assert "hop_s" in one_error_line(capsys)
    with pytest.raises(UserError, match="hop_s"):  # the library keeps the same rule
        watch_trace(StreamingDetector(model), flight, hop_s=0.05)
    with pytest.raises(UserError, match="hop_s"):
        StreamingDetector(model).run_file(flight, hop_s=0.05)


def test_watch_at_another_hop_with_the_whole_rule_given_sets_the_file_aside(model, flight,
                                                                            capsys):
    write_detector_file(model, LATENCY)
    assert main(["watch", "--model", str(model), str(flight), "--hop-s", "0.05",
                 "--threshold", "10", "--drift", "0"]) == 0
    out = capsys.readouterr().out
    assert "as given, not calibrated" in out and "not used" in out
    assert "calibrated by" not in out and "uncalibrated defaults" not in out


@pytest.mark.parametrize("hop", ["nan", "inf", "-0.1", "0"])
def test_a_hop_that_is_not_a_length_is_one_line(model, flight, capsys, hop):
    assert main(["watch", "--model", str(model), str(flight), f"--hop-s={hop}"]) == 2
    line = one_error_line(capsys)
    assert "hop-s" in line or "hop_s" in line


# ---- the calibration line says where each number came from ----

def test_explicit_settings_are_never_called_uncalibrated_defaults(model, flight, capsys):
    assert main(["watch", "--model", str(model), str(flight), "--threshold", "10",
                 "--drift", "0"]) == 0
    out = capsys.readouterr().out
    assert "as given, not calibrated" in out and "uncalibrated defaults" not in out
    assert main(["watch", "--model", str(model), str(flight), "--threshold", "10"]) == 0
    out = capsys.readouterr().out
    assert "threshold 10 (given)" in out and "the rest uncalibrated defaults" in out
    assert main(["watch", "--model", str(model), str(flight)]) == 0
    assert "uncalibrated defaults" in capsys.readouterr().out


def test_a_default_or_given_number_is_never_called_calibrated(model, flight, capsys):
    write_detector_file(model, LATENCY)
    assert main(["watch", "--model", str(model), str(flight), "--threshold", "10"]) == 0
    out = capsys.readouterr().out
    assert "threshold 10 (given), drift 0.25; the rest calibrated by diag latency" in out
    assert main(["watch", "--model", str(model), str(flight), "--rule", "k_of_n"]) == 0
    out = capsys.readouterr().out
    assert "calibrated by" not in out and "uncalibrated defaults" in out
    assert "holds a cusum rule" in out
    assert main(["watch", "--model", str(model), str(flight), "--json", "--threshold",
                 "10"]) == 0
    watched = json.loads(capsys.readouterr().out)
    assert watched["calibrated"] is False
    assert watched["settings_from"] == {"threshold": "given", "drift": "calibrated"}
    assert main(["watch", "--model", str(model), str(flight)]) == 0
    assert "threshold 3.5, drift 0.25; calibrated by diag latency on 40 calibration " \
           "flights" in capsys.readouterr().out


def test_a_setting_of_another_rule_is_refused(model, flight, capsys):
    assert main(["watch", "--model", str(model), str(flight), "--k", "2"]) == 2
    assert "--k" in one_error_line(capsys)


# ---- 8: the rpm log says what it shows ----

def write_log(path, times, rpm):
    lines = ["time_s," + ",".join(f"rotor{i}" for i in range(rpm.shape[1]))]
    lines += [f"{t:.3f}," + ",".join(f"{v:.2f}" for v in row) for t, row in zip(times, rpm)]
    path.write_text("\n".join(lines) + "\n")


def steady(times, rotors=4):
    return np.full((len(times), rotors), 5000.0)


TIMES = np.arange(0.0, 8.0, 0.05)


def test_a_log_where_no_rotor_spun_up_names_none():
    found = rotor_from_log((TIMES, steady(TIMES)), 6.0, 0.1)
    assert found["rotor"] is None and found["rotor_speed_rise"] is None
    assert "spun up" not in found["where"].replace("no rotor spun up", "")
    assert "does not say which rotor" in found["where"] and "+0.0%" not in found["where"]


def test_a_log_where_a_rotor_slowed_says_so_and_names_none():
    rpm = steady(TIMES)
    rpm[TIMES > 5.0, 2] = 4600.0  # rotor 2 slowed 8%
    found = rotor_from_log((TIMES, rpm), 6.0, 0.1)
    assert found["rotor"] is None
    assert "rotor 2 (column 3) slowed" in found["where"] and "no rotor spun up" in found["where"]


def test_a_log_where_a_rotor_spun_up_names_it():
    rpm = steady(TIMES)
    rpm[TIMES > 5.0, 1] = 5400.0  # +8%
    found = rotor_from_log((TIMES, rpm), 6.0, 0.1)
    assert found["rotor"] == 1 and found["rotor_speed_rise"] == pytest.approx(0.08, abs=0.01)
    assert "rotor 1 (column 2 of the log) spun up +8" in found["where"]


def test_watch_with_a_steady_log_does_not_name_a_rotor(model, flight, tmp_path, capsys):
    log = tmp_path / "esc.csv"
    times = np.arange(0.0, 3.01, 0.05)
    write_log(log, times, steady(times))
    assert main(["watch", "--model", str(model), str(flight), "--rpm-log", str(log),
                 *FORCED_ALARM]) == 0
    out = capsys.readouterr().out
    assert out.startswith("alarm at") and "spun up +0.0%" not in out
    assert "does not say which rotor" in out


# ---- 9: an rpm log is read in a bounded way ----

def test_a_device_or_a_folder_is_not_read_as_a_log(model, flight, tmp_path, capsys):
    for log in ("/dev/zero", str(tmp_path)):
        assert main(["watch", "--model", str(model), str(flight), "--rpm-log", log]) == 2
        line = one_error_line(capsys)
        assert log in line and "not a regular file" in line


def test_a_log_over_the_stated_size_is_refused_before_it_is_read(tmp_path, monkeypatch):
    log = tmp_path / "big.csv"
    write_log(log, TIMES, steady(TIMES))
    monkeypatch.setattr(rpm_log, "MAX_LOG_BYTES", 1000)
    monkeypatch.setattr(rpm_log, "_lines", None)  # never opened for reading
    with pytest.raises(UserError, match="big.csv.*larger than"):
        read_rpm_log(log, 6.0)


def test_a_log_without_line_ends_is_refused_at_the_first_row(tmp_path):
    log = tmp_path / "one_line.csv"
    log.write_text("time_s,a,b" + ",1" * 100_000)
    with pytest.raises(UserError, match="one_line.csv: row 1: longer than"):
        read_rpm_log(log, 1.0)


@pytest.mark.slow
def test_a_log_is_streamed_not_held_as_text(tmp_path):
    times = np.arange(0.0, 2000.0, 0.01)  # 200,000 rows, about 8 MB of text
    log = tmp_path / "long.csv"
    write_log(log, times, steady(times))
    size = log.stat().st_size
    tracemalloc.start()
    try:
        read_times, rpm = read_rpm_log(log, 1999.0)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert rpm.shape == (len(times), 4) and read_times[-1] == pytest.approx(times[-1])
    assert peak < 1.5 * size  # the packed numbers (5 x 8 bytes a row), not rows of text
