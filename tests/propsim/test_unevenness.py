"""An airframe's own healthy unevenness: the same blades and trim on every flight, checked by
FFT; a family draws one per member; bad sections are refused naming the key."""

import numpy as np
import pytest

from propsim.datasets.airframe import AIRFRAMES, parse_airframe
from propsim.datasets.family import draw_airframes, load_family
from propsim.datasets.recipe import sample_recipe
from propsim.io.errors import UserError
from propsim.io.schema import load_yaml_file
from propsim.physics.synth import render
from tests.propsim.spectrum import band_db, power_spectrum

OWN = {"blade_mismatch_db": [-10.0, -30.0, -30.0, -30.0], "rpm_trim_pct": [1.0, -1.0, 0.5, -0.5],
       "pattern_seed": 7}


def _quiet_quad_a(unevenness=None, jitter_db=0.0):
    """quad_a in free field with its noise and harmonic jitter turned down, so the rotors'
    once-per-turn tones stand out."""
    data = load_yaml_file(AIRFRAMES / "quad_a.yaml")
    data["background"]["snr_db"] = [60.0, 60.0]
    data["variation"]["broadband_db"] = [-40.0, -40.0]
    data["variation"]["harmonic_jitter_db"] = jitter_db
    data["variation"]["residual_imbalance_db"] = [-30.0, -10.0]  # drawn anew when not own
    data.setdefault("environment", {})["kind"] = "free_field"
    if unevenness is not None:
        data["unevenness"] = unevenness
    return parse_airframe(data, "quiet quad_a")


def _once_per_turn_db(frame, seed: int) -> float:
    recipe = sample_recipe(frame, "healthy", "medium", seed, 2.0)
    freqs, power = power_spectrum(render(recipe), frame.sample_rate)
    shaft_hz = np.mean([r["rpm"] for r in recipe["rotors"]]) / 60
    blade_pass = band_db(freqs, power, shaft_hz * frame.propeller.blades, 0.04)
    return band_db(freqs, power, shaft_hz, 0.04) - blade_pass


def test_own_blades_sound_the_same_on_every_flight():
    """With its own unevenness, the once-per-turn tone stands at one level flight after flight;
    drawn per clip, it wanders over the range."""
    own = [_once_per_turn_db(_quiet_quad_a(OWN), seed) for seed in range(6)]
    drawn = [_once_per_turn_db(_quiet_quad_a(), seed) for seed in range(6)]
    assert np.ptp(own) < 5.0
    assert np.ptp(drawn) > 2 * np.ptp(own)


def test_own_unevenness_fixes_the_recipe_and_keeps_every_other_draw():
    plain, own = _quiet_quad_a(), _quiet_quad_a(OWN)
    a, b = sample_recipe(plain, "healthy", "low", 3), sample_recipe(own, "healthy", "low", 3)
    c = sample_recipe(own, "healthy", "high", 4)
    assert [(r["blade_gains"], r["imbalance_phase"]) for r in b["rotors"]] == [
        (r["blade_gains"], r["imbalance_phase"]) for r in c["rotors"]]
    assert [r["residual_imbalance_db"] for r in b["rotors"]] == OWN["blade_mismatch_db"]
    assert "blade_gains" not in a["rotors"][0]
    for key in ("microphone_m", "waveform_seed", "snr_db", "level_dbfs", "wind_pct"):
        assert a[key] == b[key]
    ratios = [rb["rpm"] / ra["rpm"] for ra, rb in zip(a["rotors"], b["rotors"])]
    assert ratios == pytest.approx([1 + t / 100 for t in OWN["rpm_trim_pct"]], abs=1e-3)


def test_rendering_is_deterministic_with_own_unevenness():
    frame = _quiet_quad_a(OWN)
    recipe = sample_recipe(frame, "healthy", "medium", 11, 0.5)
    assert np.array_equal(render(recipe), render(recipe))


def test_a_section_of_the_wrong_length_is_refused_naming_the_key():
    with pytest.raises(UserError, match=r"unevenness\.rpm_trim_pct: one value per rotor: 4"):
        _quiet_quad_a({**OWN, "rpm_trim_pct": [0.0, 0.0]})
    with pytest.raises(UserError, match="blade_mismatch_db"):
        _quiet_quad_a({**OWN, "blade_mismatch_db": [3.0, -30.0, -30.0, -30.0]})


def test_family_draws_each_member_its_own():
    frames = draw_airframes(load_family("fleet_own"), 4, 5)
    levels = [f.unevenness.blade_mismatch_db for f in frames]
    assert all(f.unevenness is not None and len(f.unevenness.rpm_trim_pct) == f.rotors.count
               for f in frames)
    assert all(-36.0 <= v <= -6.0 for row in levels for v in row)
    assert len({row[0] for row in levels}) == 4  # every member its own
    again = draw_airframes(load_family("fleet_own"), 4, 5)
    assert [f.unevenness for f in again] == [f.unevenness for f in frames]
    assert frames[0].to_dict()["unevenness"]["pattern_seed"] == frames[0].unevenness.pattern_seed


def test_older_families_keep_their_members():
    """fleet_uneven has no own unevenness: its members are drawn as before, without one."""
    frames = draw_airframes(load_family("fleet_uneven"), 2, 13)
    assert all(f.unevenness is None and "unevenness" not in f.to_dict() for f in frames)
