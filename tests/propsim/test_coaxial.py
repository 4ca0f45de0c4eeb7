"""Coaxial pairs (rotors.layout: coaxial): geometry, the lower rotor's speed, and the pair's
blade-crossing tones, checked by FFT."""

import numpy as np
import pytest
from spectrum import band_db, power_spectrum

from propsim.datasets.airframe import AIRFRAMES, load_airframe, parse_airframe
from propsim.datasets.dataset import render_clip
from propsim.datasets.recipe import coaxial_pairs, rotor_positions, sample_recipe
from propsim.io.errors import UserError
from propsim.io.schema import load_yaml_file

FS = 16000


def coaxial_frame(**coaxial):
    """quad_a's rotors as an X8: four arms, each with an upper and a lower rotor; free field,
    steady speeds, so the tones stand in narrow bins."""
    data = load_yaml_file(AIRFRAMES / "quad_a.yaml")
    data["name"] = "x8"
    data["rotors"] = {**data["rotors"], "count": 8, "layout": "coaxial", "coaxial": coaxial}
    data["environment"] = {"kind": "free_field", "altitude_m": [2.0, 2.0]}
    data["variation"] = {**data.get("variation", {}), "rotor_spread_pct": 0.0,
                         "rpm_wander_pct": 0.0, "wind_pct": [0.0, 0.0]}
    return parse_airframe(data, "x8")


def test_each_arm_holds_an_upper_and_a_lower_rotor_one_spacing_apart():
    frame = coaxial_frame(spacing=0.3)
    hubs, pairs = rotor_positions(frame), coaxial_pairs(frame)
    assert hubs.shape == (8, 3) and len(pairs) == 4
    drop = 0.3 * frame.propeller.diameter_in * 0.0254
    for upper, lower in pairs:
        assert np.allclose(hubs[upper][:2], hubs[lower][:2])
        assert hubs[upper][2] - hubs[lower][2] == pytest.approx(drop)
    assert len({tuple(np.round(h[:2], 6)) for h in hubs}) == 4


def test_the_lower_rotor_spins_faster_for_its_share_of_thrust():
    recipe = sample_recipe(coaxial_frame(lower_rpm_factor=1.12), "healthy", "medium", 3, 1.0)
    rpm = np.array([r["rpm"] for r in recipe["rotors"]])
    for upper, lower in recipe["coaxial"]["pairs"]:
        assert rpm[lower] / rpm[upper] == pytest.approx(1.12)


def test_the_pair_sounds_at_the_sum_of_the_two_blade_pass_rates():
    loud = render_clip(coaxial_frame(interaction_db=-6.0), "healthy", "medium", 5, 4.0)
    quiet = render_clip(coaxial_frame(interaction_db=-80.0), "healthy", "medium", 5, 4.0)
    rpm = np.array(loud[1]["rotor_rpm"])
    upper, lower = loud[1]["coaxial"]["pairs"][0]
    crossing = loud[1]["blades"] * (rpm[upper] + rpm[lower]) / 60
    freqs, p_loud = power_spectrum(loud[0], FS)
    _, p_quiet = power_spectrum(quiet[0], FS)
    for k in (1, 2):  # the crossing tones rise; the blade-pass lines of each rotor do not
        assert band_db(freqs, p_loud, k * crossing, 0.005) > \
            band_db(freqs, p_quiet, k * crossing, 0.005) + 10
    bpf_lower = loud[1]["blades"] * rpm[lower] / 60
    assert abs(band_db(freqs, p_loud, bpf_lower, 0.005)
               - band_db(freqs, p_quiet, bpf_lower, 0.005)) < 3


def test_an_odd_coaxial_count_is_refused_with_the_key():
    data = load_yaml_file(AIRFRAMES / "quad_a.yaml")
    data["rotors"] = {**data["rotors"], "count": 7, "layout": "coaxial"}
    with pytest.raises(UserError, match="rotors.count.*even"):
        parse_airframe(data, "odd.yaml")


def test_other_layouts_keep_their_recipes_and_settings():
    frame = load_airframe(AIRFRAMES / "quad_b.yaml")
    assert "coaxial" not in sample_recipe(frame, "healthy", "medium", 1, 1.0)
    assert "coaxial" not in frame.to_dict()["rotors"] and coaxial_pairs(frame) == []
