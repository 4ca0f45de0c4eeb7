"""Sizes and ranges a user gives propsim are bounded before any work (issue 25: 10, the noise
SNR and the family whose every draw is excluded): one line on stderr, exit status 2, the option
or the file and key named, nothing written."""

import tracemalloc

import pytest
import yaml

from propsim.cli import main
from propsim.datasets import family as family_module
from propsim.datasets.family import (
    MAX_AIRFRAMES,
    draw_airframes,
    load_family,
    parse_family,
)
from propsim.datasets.fleet import generate_fleet
from propsim.datasets.noise_bank import parse_snr_range
from propsim.io.errors import UserError
from propsim.io.schema import load_yaml_file

FLEET = load_family("fleet")


def one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


# ---- 10: --airframes N ----

@pytest.mark.parametrize("n", ["1000000000", str(MAX_AIRFRAMES + 1), "0", "-3"])
def test_a_fleet_of_too_many_airframes_is_refused_at_once(tmp_path, capsys, n):
    out = tmp_path / "fleet"
    tracemalloc.start()
    try:
        assert main(["generate", "fleet", "--out", str(out), "--airframes", n]) == 2
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    line = one_error_line(capsys)
    assert "airframes" in line and str(MAX_AIRFRAMES) in line
    assert peak < 50e6 and not out.exists()


def test_the_bound_holds_before_any_draw_in_the_library_too(tmp_path, monkeypatch):
    monkeypatch.setattr(family_module, "airframe_data", None)  # nothing is drawn
    with pytest.raises(UserError, match="airframes"):
        generate_fleet(FLEET, tmp_path / "fleet", 10**9)
    with pytest.raises(UserError, match="airframes"):
        draw_airframes(FLEET, 10**9, 0)
    assert not (tmp_path / "fleet").exists()


def test_a_fleet_of_too_many_clips_in_all_is_refused(tmp_path, capsys):
    assert main(["generate", "fleet", "--out", str(tmp_path / "f"), "--airframes",
                 str(MAX_AIRFRAMES), "--clips-per-cell", "100"]) == 2
    assert "clips" in one_error_line(capsys) and not (tmp_path / "f").exists()


def test_a_family_file_asking_for_too_many_airframes_names_file_and_key(tmp_path):
    data = {**load_yaml_file(FLEET.source), "airframes": 10**9}
    with pytest.raises(UserError, match="mine.yaml: airframes: must be at most"):
        parse_family(data, "mine.yaml")


# ---- a family whose every draw is excluded ----

def test_a_family_that_only_draws_excluded_airframes_is_one_line(tmp_path, capsys):
    path = tmp_path / "narrow.yaml"
    path.write_text(yaml.safe_dump({"name": "narrow", "rotor_count": [4], "blades": [2],
                                    "diameter_in": [10.0, 10.0], "exclude": ["quad_a"]}))
    with pytest.raises(UserError, match="narrow.yaml: exclude: 50 draws"):
        draw_airframes(load_family(path), 2, 0)
    out = tmp_path / "out"
    assert main(["generate", str(path), "--out", str(out), "--airframes", "2",
                 "--clips-per-cell", "1"]) == 2
    line = one_error_line(capsys)
    assert "narrow.yaml" in line and "exclude" in line and not out.exists()


# ---- --noise-snr ----

@pytest.mark.parametrize("text", ["-1e9,-1e9", "-300,0", "0,1e9", "-21,0"])
def test_a_snr_range_outside_what_a_mix_can_mean_is_refused(text):
    with pytest.raises(UserError, match="noise-snr: LO and HI must lie between -20 and 60"):
        parse_snr_range(text)


def test_the_shipped_snr_ranges_still_pass():
    for text in ("-5,20", "0,20", "-5,5", "-20,60"):
        parse_snr_range(text)


def test_generate_with_an_absurd_snr_is_one_line_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["generate", "quad_a", "--out", str(out), "--noise", "synthetic",
                 "--noise-snr=-1e9,-1e9"]) == 2
    assert "noise-snr" in one_error_line(capsys) and not out.exists()
