"""diag watch --rpm-log: the log names the rotor; bad logs are one line and exit status 2."""

import numpy as np
import pytest
import soundfile as sf

from diag.cli import main
from diag.online.env import PropFaultEnv
from diag.online.localise import rpm_per_hop
from diag.online.which_rotor import checked_log, which_rotor


@pytest.fixture(scope="module")
def broken_flight(tmp_path_factory):
    env = PropFaultEnv(airframes=("quad_a",), flight_s=6.0, fault_probability=1.0,
                       onset_window=(0.6, 0.7))
    env.reset(seed=1)
    flight = env.unwrapped.flight
    folder = tmp_path_factory.mktemp("watch")
    wav = folder / "flight.wav"
    sf.write(wav, flight.samples, flight.sample_rate, subtype="FLOAT")
    rpm = rpm_per_hop(flight.recipe, env.hop_samples)
    times = (np.arange(len(rpm)) + 0.5) * env.hop_s
    log = folder / "esc.csv"
    write_log(log, times, rpm)
    return flight, wav, log, times, rpm


def write_log(path, times, rpm):
    lines = ["time_s," + ",".join(f"rotor{i}" for i in range(rpm.shape[1]))]
    lines += [f"{t:.3f}," + ",".join(f"{v:.2f}" for v in row) for t, row in zip(times, rpm)]
    path.write_text("\n".join(lines) + "\n")


def test_the_log_names_the_rotor_that_broke(broken_flight):
    flight, wav, log, _, _ = broken_flight
    found = which_rotor(wav, flight.onset_s + 0.4, 16000, 0.1, checked_log(wav, 16000, log))
    assert found["rotor"] == flight.faulty_rotor and found["rotor_speed_rise"] > 0.03
    blind = which_rotor(wav, flight.onset_s + 0.4, 16000, 0.1, None)
    assert blind["rotor"] is None and "unknown" in blind["where"] and blind["shaft_rpm"] > 1000


@pytest.mark.parametrize("change, reason", [
    (lambda t, r: (t[::-1].copy(), r), "does not move forward"),
    (lambda t, r: (np.r_[t[:10], t[10:] + 2.0], r), "a gap"),
    (lambda t, r: (t, np.where(np.arange(len(r))[:, None] == 7, np.nan, r)), "NaN"),
    (lambda t, r: (t[:20], r[:20]), "but the audio lasts"),
])
def test_bad_logs_are_refused_in_one_line(untrained, broken_flight, tmp_path, capsys, change,
                                          reason):
    _, wav, _, times, rpm = broken_flight
    bad = tmp_path / "bad.csv"
    write_log(bad, *change(times, rpm))
    assert main(["watch", "--model", str(untrained), str(wav), "--rpm-log", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and reason in err[0] and "bad.csv" in err[0]


def test_the_log_must_have_the_drones_rotor_count(untrained, broken_flight, capsys):
    _, wav, log, _, _ = broken_flight
    assert main(["watch", "--model", str(untrained), str(wav), "--rpm-log", str(log),
                 "--rotors", "6"]) == 2
    assert "4 rotor columns, but the drone has 6" in capsys.readouterr().err


def test_a_long_file_is_read_only_around_the_alarm(tmp_path, monkeypatch):
    from diag.online import which_rotor as module
    from propsim.io.audio import load_audio

    path = tmp_path / "x48k.wav"
    x = 0.1 * np.random.default_rng(0).standard_normal(48000 * 2)
    sf.write(path, x.astype(np.float32), 48000, subtype="FLOAT")
    short = module.heard_before(path, 16000, 9000, 25000)
    monkeypatch.setattr(module, "LONG_S", 0.5)  # the file now counts as long
    monkeypatch.setattr(module, "load_audio", None)  # and is never read whole
    np.testing.assert_allclose(module.heard_before(path, 16000, 9000, 25000), short, atol=1e-6)
    np.testing.assert_array_equal(short, load_audio(path, 16000)[9000:25000])
