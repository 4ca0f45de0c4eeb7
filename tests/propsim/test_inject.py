"""propsim.listening.inject: a broken rotor added at the rpm heard in a clip, checked by FFT."""

import dataclasses
import json

import numpy as np
import pytest
import soundfile as sf
from spectrum import band_db, power_spectrum

from propsim.datasets.recipe import sample_recipe
from propsim.io.errors import UserError
from propsim.listening.inject import draw_injection, inject
from propsim.physics.damage import DAMAGE_KINDS, Severity
from propsim.physics.synth import mean_shaft_rpm, render


@pytest.fixture(scope="module")
def healthy_clip(quad_a):
    recipe = sample_recipe(quad_a, "healthy", "medium", 11, 2.0)
    return render(recipe), float(np.mean(mean_shaft_rpm(recipe)))


def _injected(frame, clip, condition, seed=0):
    injection = draw_injection(frame, condition, np.random.default_rng(seed))
    return injection, *inject(clip, frame.sample_rate, injection)


def test_the_fault_sits_at_the_heard_shaft_rate_of_the_broken_rotor(quad_a, healthy_clip):
    clip, rpm = healthy_clip
    injection, faulty, heard = _injected(quad_a, clip, "prop_a")
    assert heard["heard_rpm"] == pytest.approx(rpm, rel=0.01)
    broken_shaft = rpm / 60 * injection["rpm_factor"]  # +21% for prop_a of a 10 in prop
    freqs, before = power_spectrum(clip, quad_a.sample_rate)
    _, after = power_spectrum(faulty, quad_a.sample_rate)
    for order in (1, 3):  # orders a healthy two-blade rotor does not make
        assert band_db(freqs, after, order * broken_shaft) > band_db(freqs, before,
                                                                     order * broken_shaft) + 10
    # the healthy rotors' blade-pass tone is still there, not drowned
    bpf = 2 * rpm / 60
    assert band_db(freqs, after, bpf) == pytest.approx(band_db(freqs, before, bpf), abs=1.0)


@pytest.mark.slow
def test_a_larger_break_is_louder(quad_a, healthy_clip):
    clip, _ = healthy_clip
    quiet = [_injected(quad_a, clip, "prop_b", seed)[2]["signature_db"] for seed in range(4)]
    loud = [_injected(quad_a, clip, "prop_a", seed)[2]["signature_db"] for seed in range(4)]
    assert np.mean(loud) > np.mean(quiet) + 6


def test_same_clip_and_parameters_give_the_same_samples(quad_a, healthy_clip):
    clip, _ = healthy_clip
    injection = draw_injection(quad_a, "prop_b", np.random.default_rng(3))
    again = json.loads(json.dumps(injection))  # the manifest keeps it as JSON
    first, _ = inject(clip, quad_a.sample_rate, injection)
    second, _ = inject(clip, quad_a.sample_rate, again)
    assert np.array_equal(first, second) and first.dtype == np.float32
    other, _ = inject(clip, quad_a.sample_rate, draw_injection(quad_a, "prop_b",
                                                               np.random.default_rng(4)))
    assert not np.array_equal(first, other)


def test_noise_without_tones_is_refused(quad_a):
    noise = np.random.default_rng(0).normal(0, 0.1, 16000).astype(np.float32)
    with pytest.raises(UserError, match="no blade-pass tones heard"):
        _injected(quad_a, noise, "prop_a")


def test_only_faults_can_be_injected(quad_a):
    with pytest.raises(UserError, match="faults to inject are prop_a, prop_b, chipped_tip"):
        draw_injection(quad_a, "healthy", np.random.default_rng(0))


def test_a_damage_kind_is_drawn_at_a_severity_in_the_airframes_range(quad_a):
    for kind in DAMAGE_KINDS:
        injection = draw_injection(quad_a, kind, np.random.default_rng(5))
        low, high = getattr(quad_a.severity, kind)
        assert low <= injection["severity"] <= high
        assert (injection["flutter"] is not None) == (kind == "cracked_blade")
    assert "severity" not in draw_injection(quad_a, "prop_a", np.random.default_rng(5))


@pytest.fixture(scope="module")
def harsh(quad_a):
    """quad_a with every damage kind at the top of its severity range."""
    top = {kind: (high, high) for kind, (_, high) in
           ((k, getattr(quad_a.severity, k)) for k in DAMAGE_KINDS)}
    return dataclasses.replace(quad_a, severity=Severity(**top))


def _harsh_injection(frame, kind, seed=0):
    return {**draw_injection(frame, kind, np.random.default_rng(seed)), "level_db": 3.0}


def _rise_db(frame, clip, injection, centres_hz, half_width_hz=3.0, against=None):
    """How much the injection raises the power within ``half_width_hz`` of ``centres_hz``
    over ``against`` (default: the clip itself)."""
    freqs, before = power_spectrum(clip if against is None else against, frame.sample_rate)
    _, after = power_spectrum(inject(clip, frame.sample_rate, injection)[0], frame.sample_rate)
    band = np.zeros(len(freqs), bool)
    for centre in centres_hz:
        band |= np.abs(freqs - centre) < half_width_hz
    return 10 * np.log10(after[band].sum() / before[band].sum())


def test_a_mass_on_one_blade_adds_a_once_per_turn_line_at_the_same_speed(harsh, healthy_clip):
    clip, rpm = healthy_clip
    injection = _harsh_injection(harsh, "added_mass")
    assert injection["rpm_factor"] == 1.0  # no aerodynamic change: the rotor keeps its speed
    assert _rise_db(harsh, clip, injection, [rpm / 60]) > 6


def test_a_bent_blade_adds_the_orders_a_balanced_rotor_does_not_make(harsh, healthy_clip):
    clip, rpm = healthy_clip
    injection = _harsh_injection(harsh, "bent_blade")
    assert injection["rpm_factor"] > 1.05  # a quarter of one blade's lift lost: it speeds up
    shaft = rpm / 60 * injection["rpm_factor"]
    assert _rise_db(harsh, clip, injection, [shaft]) > 10
    assert _rise_db(harsh, clip, injection, [3 * shaft]) > 4


def test_a_cracked_blade_flutters_at_its_bending_mode(harsh, healthy_clip):
    """Fluttering at 2.5 shaft orders, the blade's tones gain sidebands half-way between the
    shaft orders, where the same damaged rotor without the flutter adds nothing."""
    clip, rpm = healthy_clip
    injection = _harsh_injection(harsh, "cracked_blade", seed=2)
    shaft = rpm / 60 * injection["rpm_factor"]
    injection["flutter"] = {**injection["flutter"], "hz": 2.5 * shaft}
    steady, _ = inject(clip, harsh.sample_rate, {**injection, "flutter": None})
    half_orders = [(k + 0.5) * shaft for k in range(1, 9)]
    assert _rise_db(harsh, clip, injection, half_orders, against=steady) > 3


@pytest.mark.slow
def test_real_bebop_clips_take_a_fault_at_their_own_rpm(realdata):
    """Real healthy Bebop 2 clips (3 blades): the heard rpm is plausible and prop_a is louder."""

    from propsim.datasets.airframe import load_airframe

    frame = load_airframe("quad_6in_3blade")
    files = sorted(p for p in (realdata / "alemadi" / "bebop").glob("B_*.wav"))[:12:3]
    loud, quiet = [], []
    for f in files:
        samples, rate = sf.read(f, dtype="float32")
        _, faulty, heard = _injected(frame, samples, "prop_a")
        assert 6000 < heard["heard_rpm"] < 11000  # ~8,450 rpm heard by diag rpm
        assert faulty.shape == samples.shape and np.abs(faulty).max() <= 1.0
        loud.append(heard["signature_db"])
        quiet.append(_injected(frame, samples, "prop_b")[2]["signature_db"])
    assert np.mean(loud) > np.mean(quiet)
