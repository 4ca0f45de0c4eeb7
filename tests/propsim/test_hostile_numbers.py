"""Class 3: every number finite and in range, every size bounded before starting."""

import pytest

from propsim.cli import main
from tests.propsim.hostile import QUAD_B, airframe_with, refused


@pytest.mark.parametrize("old, new, match", [
    ("pwm_hz: 1800.0", "pwm_hz: .inf", "finite"),
    ("pwm_hz: 1800.0", "pwm_hz: .nan", "finite"),
    ("mass_kg: 1.75", "mass_kg: 1e30", "at most 100"),
    ("mass_kg: 1.75", "mass_kg: -.inf", "finite"),
    ("diameter_in: 10.0", "diameter_in: 1e-300", "at least 1"),
    ("sample_rate: 16000", "sample_rate: 100000000", "at most 192000"),
    ("room_max_m: [10.0, 8.0, 4.0]", "room_max_m: [5000.0, 8.0, 4.0]", "at most 50"),
    ("rt60_s: [0.25, 0.7]", "rt60_s: [0.25, 1e9]", "at most 5"),
    ("snr_db: [10.0, 25.0]", "snr_db: [10.0, .inf]", "finite"),
    ("position_m: [0.05, 0.0, -0.08]", "position_m: [1e300, 0.0, -0.08]", "at most"),
])
def test_config_numbers_name_their_bounds(tmp_path, capsys, old, new, match):
    frame = airframe_with(tmp_path, old, new)
    refused(capsys, main, ["generate", frame, "--out", tmp_path / "out",
                           "--clips-per-cell", "1", "--duration", "0.2"], match)
    assert not (tmp_path / "out").exists()


def test_exponent_text_is_a_number(tmp_path):
    frame = airframe_with(tmp_path, "mass_kg: 1.75", "mass_kg: 175e-2")
    assert main(["render", str(frame), "--condition", "healthy", "--thrust", "low",
                 "--duration", "0.2", "--out", str(tmp_path / "x.wav")]) == 0


@pytest.mark.parametrize("flags, match", [
    (["--clips-per-cell", "100000000"], "more than"),
    (["--duration", "1e5"], "between"),
    (["--duration", "1e-6"], "between"),
    (["--duration", "nan"], "finite"),
    (["--duration", "inf"], "finite"),
    (["--workers", "1000"], "workers"),
    (["--workers", "0"], "workers"),
])
def test_sizes_are_bounded_before_anything_is_written(tmp_path, capsys, flags, match):
    refused(capsys, main, ["generate", QUAD_B, "--out", tmp_path / "out", *flags], match)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("kwargs, match", [
    ({"hold_s": (1e-9, 1e-9)}, "hold_s"), ({"ramp_s": (1e-9, 2.0)}, "ramp_s"),
    ({"flight_s": 1e6}, "flight_s"), ({"flight_s": 0.5}, "flight_s"),
    ({"flight_s": float("nan")}, "flight_s"), ({"fault_probability": float("nan")}, "fault"),
])
def test_environment_arguments_are_bounded(kwargs, match):
    from diag.online.flight import FlightSettings
    from propsim.io.errors import UserError

    with pytest.raises(UserError, match=match):
        FlightSettings(**kwargs)
