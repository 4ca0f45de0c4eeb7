"""The kinds of damage of propsim/physics/damage.py, checked by FFT: which shaft orders of the
damaged rotor rise, by how much, and what does not change."""

import copy

import numpy as np
import pytest
from spectrum import band_db, power_spectrum

from propsim.datasets.airframe import AIRFRAMES, parse_airframe
from propsim.datasets.dataset import generate, render_clip
from propsim.datasets.recipe import sample_recipe
from propsim.io.dataset_folder import read_manifest
from propsim.io.errors import UserError
from propsim.io.schema import load_yaml_file
from propsim.physics.synth import mean_shaft_rpm, render

FS = 16000
SEEDS = (1, 2)


def quiet_frame(**severity):
    """quiet quad_a (as in conftest) with fixed severities."""
    data = load_yaml_file(AIRFRAMES / "quad_a.yaml")
    data["background"]["snr_db"] = [40.0, 40.0]
    data["variation"]["broadband_db"] = [-30.0, -30.0]
    data["severity"] = {k: [v, v] for k, v in severity.items()}
    return parse_airframe(data, "quiet quad_a")


def order_rise_db(frame, condition, seed, orders=(1, 2, 3)):
    """Power at shaft orders of the damaged rotor, damaged clip minus healthy clip (dB)."""
    healthy, _ = render_clip(frame, "healthy", "medium", seed, 4.0)
    damaged, sidecar = render_clip(frame, condition, "medium", seed, 4.0)
    shaft_hz = sidecar["rotor_rpm"][sidecar["faulty_rotor"]] / 60
    freqs, p_damaged = power_spectrum(damaged, FS)
    _, p_healthy = power_spectrum(healthy, FS)
    return np.array([band_db(freqs, p_damaged, k * shaft_hz)
                     - band_db(freqs, p_healthy, k * shaft_hz) for k in orders])


@pytest.mark.parametrize("seed", SEEDS)
def test_a_chipped_tip_lights_up_odd_orders_and_more_so_when_bigger(seed):
    small = order_rise_db(quiet_frame(chipped_tip=0.03), "chipped_tip", seed)
    big = order_rise_db(quiet_frame(chipped_tip=0.10), "chipped_tip", seed)
    assert np.all(big[[0, 2]] >= 6), big
    assert np.all(big[[0, 2]] > small[[0, 2]] + 3), (small, big)


def test_a_chipped_tip_spins_the_rotor_up_less_than_the_paper_break():
    frame = quiet_frame(chipped_tip=0.10)
    chipped = sample_recipe(frame, "chipped_tip", "medium", 1)["fault"]
    broken = sample_recipe(frame, "prop_a", "medium", 1)["fault"]
    assert 1.0 < chipped["rpm_factor"] < broken["rpm_factor"]
    assert chipped["blade_radii_in"][0] == pytest.approx(5.0 * 0.9)


@pytest.mark.parametrize("seed", SEEDS)
def test_a_bent_blade_changes_loading_and_speed_but_not_radius_or_mass(seed):
    frame = quiet_frame(bent_blade=0.2)
    rise = order_rise_db(frame, "bent_blade", seed)
    assert np.all(rise[[0, 2]] >= 6), rise
    recipe = sample_recipe(frame, "bent_blade", "medium", seed)
    fault = recipe["fault"]
    assert fault["blade_radii_in"] == [5.0, 5.0] and fault["imbalance"] == 0.0
    assert fault["blade_loading"][0] == pytest.approx(0.8)
    rpm = mean_shaft_rpm(recipe)
    healthy = mean_shaft_rpm(sample_recipe(frame, "healthy", "medium", seed))
    broken = fault["rotor"]
    assert rpm[broken] > 1.03 * healthy[broken]


@pytest.mark.parametrize("seed", SEEDS)
def test_added_mass_raises_the_once_per_turn_tone_and_leaves_speed_and_blade_pass_alone(seed):
    frame = quiet_frame(added_mass=0.15)
    rise = order_rise_db(frame, "added_mass", seed)
    assert rise[0] >= 10, rise
    assert abs(rise[1]) < 1.0, rise  # the blade-pass tone is the same loading as before
    recipe = sample_recipe(frame, "added_mass", "medium", seed)
    assert mean_shaft_rpm(recipe) == mean_shaft_rpm(sample_recipe(frame, "healthy", "medium",
                                                                   seed))
    assert recipe["fault"]["blade_loading"] == [1.0, 1.0]


def between_orders(freqs, shaft_hz, low=50.0, high=1500.0):
    """Bins away (more than 3%) from every shaft order of every rotor: where no steady tone is."""
    keep = (freqs > low) & (freqs < high)
    for f1 in shaft_hz:
        keep &= np.abs(freqs - np.round(freqs / f1) * f1) > 0.03 * freqs
    return keep


@pytest.mark.parametrize("seed", SEEDS)
def test_a_cracked_blade_spreads_its_tones_into_flutter_sidebands_between_the_orders(seed):
    recipe = sample_recipe(quiet_frame(cracked_blade=0.25), "cracked_blade", "medium", seed, 4.0)
    steady = copy.deepcopy(recipe)
    steady["fault"]["flutter"]["depth"] = 0.0  # the same blade, its loading not fluttering
    freqs, p_crack = power_spectrum(render(recipe), FS)
    _, p_steady = power_spectrum(render(steady), FS)
    gaps = between_orders(freqs, np.array(mean_shaft_rpm(recipe)) / 60)
    assert 10 * np.log10(p_crack[gaps].sum() / p_steady[gaps].sum()) >= 5
    bpf = 2 * mean_shaft_rpm(recipe)[recipe["fault"]["rotor"]] / 60
    assert abs(band_db(freqs, p_crack, bpf) - band_db(freqs, p_steady, bpf)) < 1.0


def test_every_kind_is_labelled_faulty_with_its_severity_in_the_manifest(tmp_path):
    counts = {"healthy": 1, "prop_a": 1, "chipped_tip": 1, "bent_blade": 1, "added_mass": 1,
              "cracked_blade": 1}
    frame = quiet_frame()
    rows, _ = read_manifest(generate(frame, tmp_path / "d", counts, 0.25, seed=5) / "manifest.csv")
    by = {}
    for row in rows:
        by.setdefault(row["condition"], []).append(row)
    assert {r["label"] for r in by["healthy"]} == {"healthy"}
    assert {r["severity"] for r in by["healthy"]} == {""}
    assert float(by["prop_a"][0]["severity"]) == pytest.approx(1 - 3.6 / 5, abs=1e-4)
    for kind, (low, high) in {"chipped_tip": (0.02, 0.10), "bent_blade": (0.05, 0.25),
                              "added_mass": (0.03, 0.15), "cracked_blade": (0.05, 0.25)}.items():
        assert {r["label"] for r in by[kind]} == {"faulty"}
        assert all(low <= float(r["severity"]) <= high for r in by[kind]), kind


def test_a_paper_only_dataset_plans_no_new_kinds(tmp_path):
    from propsim.datasets.dataset import cell_counts

    assert list(cell_counts(2)) == ["healthy", "prop_a", "prop_b"]
    assert list(cell_counts({"healthy": 1, "bent_blade": 0})) == ["healthy", "prop_a", "prop_b"]


@pytest.mark.parametrize("bad, reason", [
    ({"chipped_tip": [0.1, 0.05]}, "min above max"),
    ({"chipped_tip": [0.02, 0.9]}, "at most 0.5"),
    ({"dented": [0.1, 0.2]}, "unknown key"),
])
def test_a_bad_severity_range_names_file_key_and_reason(bad, reason):
    data = load_yaml_file(AIRFRAMES / "quad_a.yaml")
    data["severity"] = bad
    with pytest.raises(UserError, match=reason) as caught:
        parse_airframe(data, "my.yaml")
    assert "my.yaml: severity." in str(caught.value)


def test_unknown_kinds_and_lengths_for_unbroken_kinds_are_refused():
    frame = quiet_frame()
    with pytest.raises(UserError, match="unknown condition 'dented'"):
        sample_recipe(frame, "dented", "medium", 1)
    with pytest.raises(UserError, match="broken blade"):
        sample_recipe(frame, "bent_blade", "medium", 1, damaged_length_in=9.0)
