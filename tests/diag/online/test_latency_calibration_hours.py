"""How many calibration flights diag latency flies: by default enough healthy hours for the 95%
bound to show the false-alarm target, topped up when chance falls short; a count asked for
that cannot show it is refused before any flight."""

import math
from types import SimpleNamespace

import pytest

from diag.cli import main
from diag.online.flight import FlightSettings
from diag.online.latency import calibration_flights, expected_healthy_s, fly_for_hours
from diag.online.latency_calibration import DEFAULT_CRITERION, hours_to_show
from diag.online.latency_metrics import TARGETS, upper_95
from propsim.io.errors import UserError

HOP = 1600  # 0.1 s at 16 kHz


def test_the_default_calibration_must_show_the_target_at_95_percent():
    assert DEFAULT_CRITERION == "upper_95" and TARGETS["false_alarms_per_hour"] == 0.5
    need = hours_to_show(0.5, "upper_95")
    assert need == pytest.approx(5.99, abs=0.01)  # about 3 / target
    assert upper_95(0, need) == pytest.approx(0.5)  # no false alarm in that time: just shown
    assert upper_95(0, need * 0.99) > 0.5  # any less cannot show it
    assert hours_to_show(0.5, "rate") == 0.0


def test_default_calibration_flights_hold_the_hours_the_criterion_needs():
    settings = FlightSettings(airframes=("quad_b",))  # 30 s flights, half of them broken
    per_flight_s = expected_healthy_s(30.0, 0.5, (0.2, 0.8))
    assert per_flight_s == pytest.approx(22.5)
    need = hours_to_show(0.5, "upper_95")
    n = calibration_flights(None, 20, need, settings, 0.5)
    assert n == math.ceil(need * 3600 / per_flight_s) == 959
    assert calibration_flights(None, 2000, need, settings, 0.5) == 2000  # never fewer than asked
    assert calibration_flights(None, 20, 0.0, settings, 0.5) == 20  # "rate" needs none
    assert calibration_flights(959, 20, need, settings, 0.5) == 959


def test_too_few_calibration_flights_for_the_criterion_are_refused_in_one_line():
    settings = FlightSettings(airframes=("quad_b",))
    with pytest.raises(UserError) as info:
        calibration_flights(100, 100, hours_to_show(0.5, "upper_95"), settings, 0.5)
    text = str(info.value)
    assert "--calibration-episodes 100" in text and "0.62 healthy hours" in text
    assert "6.0 h (about 959 flights)" in text and "--calibrate-by rate" in text
    assert "\n" not in text


@pytest.mark.parametrize("asked", [0, -3, 2.5, True])
def test_a_calibration_count_that_is_no_whole_number_is_refused(asked):
    with pytest.raises(UserError, match="--calibration-episodes: a whole number >= 1"):
        calibration_flights(asked, 10, 0.0, FlightSettings(airframes=("quad_b",)), 0.5)


def test_a_target_that_would_take_days_to_show_is_refused():
    with pytest.raises(UserError) as info:
        calibration_flights(None, 10, hours_to_show(1e-4, "upper_95"),
                            FlightSettings(airframes=("quad_b",)), 1e-4)
    assert "--false-alarms-per-hour 0.0001" in str(info.value)
    assert "more than 1000" in str(info.value) and "--calibrate-by rate" in str(info.value)


def test_the_command_refuses_a_calibration_that_cannot_show_its_target(untrained, tmp_path,
                                                                       capsys):
    model = tmp_path / "m.pt"
    model.write_bytes(untrained.read_bytes())
    assert main(["latency", "--model", str(model), "--airframe", "quad_a", "--episodes", "1",
                 "--calibration-episodes", "5"]) == 2
    err = capsys.readouterr().err
    assert "--calibration-episodes 5" in err and len(err.strip().splitlines()) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.pt"]  # no detector file


def _fake_fly(healthy_s: float):
    """Flights of ``healthy_s`` healthy seconds each, one per seed, recording the seeds flown."""
    flown = []

    def fly(seeds):
        flown.extend(seeds)
        hops = round(healthy_s * 16000 / HOP)
        return [{"seed": s, "onset_s": None, "p": [0.0] * hops, "hop_samples": HOP,
                 "sample_rate": 16000} for s in seeds]
    return fly, flown


def test_fly_for_hours_tops_up_with_the_next_seeds_until_the_hours_are_heard():
    # flights expected to hold 22.5 s hold 10 s: the first count falls short, more follow
    fly, flown = _fake_fly(10.0)
    bar = SimpleNamespace(total=4)
    flights = fly_for_hours(fly, 100, 4, 115 / 3600, bar, FlightSettings(airframes=("quad_b",)))
    assert sum(len(f["p"]) for f in flights) * HOP / 16000 >= 115
    assert flown == list(range(100, 100 + len(flights))) and len(flights) == 12
    assert bar.total == len(flights)
    fly, flown = _fake_fly(10.0)
    assert len(fly_for_hours(fly, 0, 4, None, bar, FlightSettings(airframes=("quad_b",)))) == 4
