"""The physics, checked by FFT on rendered clips against the rpm in the clip's sidecar."""

import numpy as np
import pytest
from scipy import signal
from spectrum import band_db, power_spectrum

from propsim.datasets.dataset import render_clip

FS = 16000


def fault_orders_db(frame, condition, thrust, seed):
    """Power at shaft orders 1 and 3 of the broken rotor, faulty clip minus healthy clip (dB)."""
    healthy, _ = render_clip(frame, "healthy", thrust, seed, 6.0)
    faulty, sidecar = render_clip(frame, condition, thrust, seed, 6.0)
    shaft_hz = sidecar["rotor_rpm"][sidecar["faulty_rotor"]] / 60
    freqs, p_faulty = power_spectrum(faulty, FS)
    _, p_healthy = power_spectrum(healthy, FS)
    return np.array([band_db(freqs, p_faulty, k * shaft_hz)
                     - band_db(freqs, p_healthy, k * shaft_hz)
                     for k in (1, 3)])


def test_strongest_tones_of_a_healthy_clip_sit_on_blade_pass_multiples(quad_a):
    samples, sidecar = render_clip(quad_a, "healthy", "medium", 7, 6.0)
    freqs, power = power_spectrum(samples, FS)
    bpfs = np.array(sidecar["rotor_rpm"]) / 60 * sidecar["blades"]
    resolution = freqs[1]
    peaks, _ = signal.find_peaks(power, distance=int(20 / resolution))
    peaks = peaks[(freqs[peaks] > 20) & (freqs[peaks] < 4000)]
    strongest = freqs[peaks[np.argsort(power[peaks])[-6:]]]
    for f in strongest:
        harmonic = np.round(f / bpfs.mean())
        assert harmonic >= 1
        assert np.min(np.abs(f - harmonic * bpfs)) < 0.01 * f, (f, bpfs)


@pytest.mark.parametrize("condition", ["prop_a", "prop_b"])
@pytest.mark.parametrize("seed", [1, 2])
def test_a_broken_blade_puts_energy_at_shaft_orders_that_are_not_bpf_multiples(
        quiet_quad_a, condition, seed):
    assert np.all(fault_orders_db(quiet_quad_a, condition, "medium", seed) >= 10)


@pytest.mark.slow
def test_prop_a_breaks_the_symmetry_more_than_prop_b(quiet_quad_a):
    for seed in (1, 2, 3):
        a = fault_orders_db(quiet_quad_a, "prop_a", "medium", seed)
        b = fault_orders_db(quiet_quad_a, "prop_b", "medium", seed)
        assert 10 * np.log10(np.sum(10 ** (a / 10))) > 10 * np.log10(np.sum(10 ** (b / 10)))


def test_realistic_noise_still_shows_the_once_per_turn_tone(quad_a):
    for seed in (1, 2):
        assert fault_orders_db(quad_a, "prop_a", "medium", seed)[0] >= 10


def test_rpm_rises_with_thrust_and_the_spectrum_follows_it(quiet_quad_a):
    measured = []
    for thrust in ("low", "medium", "high"):
        samples, sidecar = render_clip(quiet_quad_a, "healthy", thrust, 3, 6.0)
        bpfs = np.array(sidecar["rotor_rpm"]) / 60 * sidecar["blades"]
        freqs, power = power_spectrum(samples, FS)
        near = (freqs > 0.9 * bpfs.min()) & (freqs < 1.1 * bpfs.max())
        peak = freqs[near][np.argmax(power[near])]
        assert np.min(np.abs(peak - bpfs)) < 0.005 * peak  # on one rotor's blade-pass tone
        measured.append(np.mean(sidecar["rotor_rpm"]))
    assert measured[0] < measured[1] < measured[2]


@pytest.mark.parametrize("condition", ["prop_a", "prop_b"])
def test_the_damaged_rotor_spins_faster_than_the_other_three(quiet_quad_a, condition):
    samples, sidecar = render_clip(quiet_quad_a, condition, "medium", 4, 6.0)
    rpm = np.array(sidecar["rotor_rpm"])
    broken = sidecar["faulty_rotor"]
    assert rpm[broken] > 1.03 * np.delete(rpm, broken).max()
    # and its own blade-pass tone is there in the spectrum, away from the other rotors'
    freqs, power = power_spectrum(samples, FS)
    bpf = rpm[broken] / 60 * 2
    floor = np.median(power[(freqs > 50) & (freqs < 2000)])
    assert band_db(freqs, power, bpf, 0.005) > 10 * np.log10(floor) + 20


def test_a_fault_onset_changes_the_sound_only_after_the_onset(quiet_quad_a):
    onset = 3.0
    samples, sidecar = render_clip(quiet_quad_a, "prop_a", "medium", 5, 6.0, fault_onset_s=onset)
    healthy, healthy_sidecar = render_clip(quiet_quad_a, "healthy", "medium", 5, 6.0)
    broken = sidecar["faulty_rotor"]
    shaft_hz = healthy_sidecar["rotor_rpm"][broken] / 60 * sidecar["fault"]["rpm_factor"]
    half = int(onset * FS)
    # the controller spins the broken rotor up within a few tenths of a second
    margin = int(0.3 * FS)

    def relative_once_per_turn(x, f1):
        freqs, power = power_spectrum(x, FS)
        total = 10 * np.log10(power.sum())
        return band_db(freqs, power, f1, 0.03) - total

    before = relative_once_per_turn(samples[: half - 160], shaft_hz)
    before_healthy = relative_once_per_turn(healthy[: half - 160], shaft_hz)
    after = relative_once_per_turn(samples[half + margin:], shaft_hz)
    assert abs(before - before_healthy) < 3.0  # the same noise floor: nothing new before
    assert after > before + 10
    assert sidecar["fault"]["onset_s"] == onset


def test_nothing_before_the_break_depends_on_what_comes_after(quiet_quad_a):
    from propsim.datasets.recipe import sample_recipe
    from propsim.physics.synth import render
    early = render(sample_recipe(quiet_quad_a, "prop_a", "low", 8, 3.0, fault_onset_s=1.0))
    late = render(sample_recipe(quiet_quad_a, "prop_a", "low", 8, 3.0, fault_onset_s=2.0))
    assert np.array_equal(early[:FS], late[:FS])
