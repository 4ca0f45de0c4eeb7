"""A damaged propeller's sound added to a real recording of a healthy drone.

Most users own healthy recordings only. This module gives them faulty stand-ins: the rpm is
heard in the recording (``propsim.listening.rpm``), and the tones of one damaged rotor are
added at that rate, with the same physics that ``synth`` renders: a blade broken short
(prop_a, prop_b: ``recipe.fault_physics``) or any kind of ``propsim.physics.damage`` at a
severity drawn from the airframe's range (``damage_fault``): the faster spin, the unequal
blade loading, the once-per-turn imbalance, a cracked blade's flutter. The added rotor is
as loud as one rotor of the recording at its blade-pass tone (times ``level_db``), louder by
rpm^2 because it spins faster.

What it is not: the recording's own rotor keeps spinning healthy underneath (nothing can be
subtracted from a mixture), the frame's vibration and the broken rotor's broadband modulation
are not added. An injected clip is therefore evidence of a different kind than a recorded
break; datasets mark it so (``evidence: injected``).

As with a clip's recipe, ``draw_injection`` draws every random choice into a plain dict and
``inject`` applies it purely: the same clip and dict give the same samples.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import welch

from propsim.datasets.airframe import Airframe
from propsim.datasets.recipe import fault_physics
from propsim.io.errors import UserError
from propsim.listening.rpm import track_rpm
from propsim.physics.damage import DAMAGE_KINDS, PAPER_FAULTS, damage_fault
from propsim.physics.rotor import GRAVITY, blade_thrust_share, hover_rpm
from propsim.physics.synth import (
    HIGHEST_TONE,
    TABLE_SIZE,
    RevolutionLookup,
    cracked_blade_flutter,
    render,
    tone_table,
)

LEVEL_DB = (-6.0, 3.0)  # the broken rotor's tones re one rotor's tones heard in the clip
TRACK_FRAME_S, TRACK_HOP_S = 0.5, 0.1  # the heard rpm follows the clip at this resolution
TONE_BAND = 0.03  # relative half-width of the band that holds the rotors' tones at a harmonic
TONE_HARMONICS = 8  # blade-pass harmonics whose tone power sets the level
RPM_MARGIN = 1.25  # the rpm is searched this far beyond the airframe's low and high thrust
MIN_TONE_DB = -3.0  # tones weaker than this against the noise in their bands are not heard
SIGNATURE_ORDERS = 2  # the signature is measured at the shaft orders up to this many BPFs
# A fault whose signature is at least this is audible: louder than the drone's own sound at
# the rotor's shaft orders. The one line between heard and buried faults that enrolment's
# taught stand-ins and every benchmark's "audible" figures draw.
AUDIBLE_SIGNATURE_DB = 0.0
INJECTED_KINDS = PAPER_FAULTS + DAMAGE_KINDS


def draw_injection(frame: Airframe, condition: str, rng: np.random.Generator) -> dict:
    """The injection's parameters: ``frame``'s damaged propeller for ``condition`` (prop_a or
    prop_b, a blade broken to the airframe's length; or a kind of ``DAMAGE_KINDS`` at a
    severity drawn from the airframe's range), a level and the tone phases. ``frame`` should
    be the drone's twin or an airframe with the same propellers."""
    if condition not in INJECTED_KINDS:
        raise UserError(f"condition: faults to inject are {', '.join(INJECTED_KINDS)}, got "
                        f"{condition!r}")
    prop = frame.propeller
    rpm = [hover_rpm(getattr(frame.thrust, level) * frame.mass_kg * GRAVITY / frame.rotors.count,
                     prop.diameter_in, prop.thrust_coefficient) for level in ("low", "high")]
    bpf_range = [rpm[0] / RPM_MARGIN * prop.blades / 60, rpm[1] * RPM_MARGIN * prop.blades / 60]
    level_db, phase_seed = float(rng.uniform(*LEVEL_DB)), int(rng.integers(2**63))
    fault = _drawn_fault(frame, condition, rng)  # after the level and phases: prop_a and
    drawn = {"condition": condition, "airframe": frame.name,  # prop_b draw as they always did
             "blades": frame.propeller.blades,
             "rotors": frame.rotors.count, "diameter_in": frame.propeller.diameter_in,
             "envelope_decay": frame.propeller.harmonic_decay, "motor_poles": frame.motor.poles,
             "motor_tone_db": frame.motor.tone_level_db,
             "harmonic_jitter_db": frame.variation.harmonic_jitter_db,
             "bpf_range_hz": [round(f, 2) for f in bpf_range],
             "blade_radii_in": fault["blade_radii_in"], "rpm_factor": fault["rpm_factor"],
             "imbalance": fault["imbalance"], "level_db": level_db, "phase_seed": phase_seed}
    if condition in DAMAGE_KINDS:
        drawn.update(severity=fault["severity"], blade_loading=fault["blade_loading"],
                     flutter=fault["flutter"])
    return drawn


def _drawn_fault(frame: Airframe, condition: str, rng: np.random.Generator) -> dict:
    if condition in PAPER_FAULTS:
        return fault_physics(frame, 0, frame.damaged_length_in(condition), None)
    severity = float(rng.uniform(*getattr(frame.severity, condition)))
    return damage_fault(frame, condition, severity, 0, None, rng)


def inject(samples: np.ndarray, fs: int, injection: dict) -> tuple[np.ndarray, dict]:
    """``samples`` with the broken rotor added; also what was heard (rpm, tone level).

    The rpm is searched within ``injection["bpf_range_hz"]`` (the airframe's thrust range), so
    a clip whose fundamental is buried is not read an octave off. Raises UserError when no
    blade-pass tone stands above the noise: there is no rate to put the fault at.
    """
    x = np.asarray(samples, dtype=np.float64)
    if not np.any(x):
        raise UserError("silent: no blade-pass tone to put a fault at")
    blades = injection["blades"]
    heard = track_rpm(x, fs, blades, TRACK_FRAME_S, TRACK_HOP_S, *injection["bpf_range_hz"])
    tone_power, tone_db = _tone_power(x, fs, heard.median_bpf_hz)
    if tone_db < MIN_TONE_DB:
        raise UserError(f"no blade-pass tones heard above the noise near "
                        f"{heard.median_bpf_hz:.0f} Hz ({max(tone_db, -99.0):.1f} dB): nowhere "
                        f"to put a fault")
    times = np.arange(len(x)) / fs
    shaft_hz = np.interp(times, heard.times_s, heard.rpm / 60) * injection["rpm_factor"]
    rotor, rotor_power = _broken_rotor(shaft_hz, fs, injection)
    # one rotor's share of the heard tones; a faster rotor is louder (amplitude ~ rpm^2)
    wanted = tone_power / injection["rotors"] * injection["rpm_factor"] ** 4
    gain = np.sqrt(wanted / rotor_power) * 10 ** (injection["level_db"] / 20)
    added = gain * rotor
    out = np.clip(x + added, -1.0, 1.0)
    signature = signature_db(x, added, fs, float(np.median(shaft_hz)), heard.median_bpf_hz,
                             blades)
    return out.astype(np.float32), {"heard_rpm": round(heard.median_rpm, 2),
                                    "tone_db": round(tone_db, 2),
                                    "signature_db": round(signature, 2)}


def recipe_signature_db(recipe: dict) -> float:
    """``signature_db`` of a synthetic faulty clip: against its healthy counterpart, the same
    recipe without the fault (same rpm, room, noise and gain; ``recipe.py``)."""
    fault = recipe["fault"]
    healthy = render({**recipe, "fault": None})
    faulty = render(recipe)
    rpm = np.array([r["rpm"] for r in recipe["rotors"]])
    return signature_db(healthy, faulty.astype(np.float64) - healthy, recipe["sample_rate"],
                        rpm[fault["rotor"]] * fault["rpm_factor"] / 60,
                        rpm.mean() * recipe["blades"] / 60, recipe["blades"])


def signature_db(clip: np.ndarray, added: np.ndarray, fs: int, shaft_hz: float, bpf_hz: float,
                 blades: int) -> float:
    """How loud the damage is in the clip: the added power at the broken rotor's shaft orders
    that a healthy rotor does not make (1x, 2x, ... but not the BPF multiples), over the clip's
    own power in the same bands, in dB; bands that fall on the clip's own blade-pass harmonics
    (``bpf_hz``) are left out. At 0 dB those bands rise by 3 dB; far below it the fault is
    buried in the drone's noise, and a label on it says more than the audio does."""
    orders = [k for k in range(1, SIGNATURE_ORDERS * blades + 2) if k % blades]
    freqs, clip_power = welch(clip, fs, nperseg=min(len(clip), 4096))
    _, added_power = welch(added, fs, nperseg=min(len(added), 4096))
    bands = np.zeros(len(freqs), bool)
    for k in orders:
        bands |= np.abs(freqs - k * shaft_hz) < TONE_BAND * k * shaft_hz
    for h in range(1, int(freqs[-1] / bpf_hz) + 1):
        bands &= np.abs(freqs - h * bpf_hz) >= TONE_BAND * h * bpf_hz
    return float(10 * np.log10(added_power[bands].sum() / (clip_power[bands].sum() + 1e-30)
                               + 1e-30))


def _broken_rotor(shaft_hz: np.ndarray, fs: int, injection: dict) -> tuple[np.ndarray, float]:
    """One rotor's tones with the damaged propeller, and their power at the blade-pass
    harmonics (TONE_HARMONICS of them: the part of it that compares with the heard tones)."""
    rng = np.random.default_rng(injection["phase_seed"])
    blades = injection["blades"]
    orders = np.arange(1, int(HIGHEST_TONE * fs / shaft_hz.max()) + 1)
    phases = np.exp(2j * np.pi * rng.uniform(size=len(orders) + 4))
    jitter = 10 ** (rng.normal(0.0, injection["harmonic_jitter_db"], len(orders)) / 20)
    share = blade_thrust_share(np.array(injection["blade_radii_in"]), injection["diameter_in"] / 2)
    share = share * np.asarray(injection.get("blade_loading", 1.0))  # a bent or cracked blade
    table = tone_table(injection, share, orders, phases, jitter, injection["imbalance"])
    amplitudes = np.abs(np.fft.rfft(table[:-1])) * 2 / TABLE_SIZE
    harmonics = amplitudes[blades: blades * TONE_HARMONICS + 1: blades]
    angle = RevolutionLookup(np.cumsum(shaft_hz) / fs + rng.uniform())
    rotor = angle.read(table)
    if injection.get("flutter"):  # the cracked blade's loading flutters, as synth renders it
        rotor = rotor + cracked_blade_flutter(injection, angle, share, orders, phases, jitter,
                                              injection["flutter"], fs)
    return rotor, float(np.sum(harmonics ** 2) / 2)


def _tone_power(x: np.ndarray, fs: int, bpf: float) -> tuple[float, float]:
    """(power of the rotors' tones at the first TONE_HARMONICS blade-pass harmonics, their
    level in dB above the noise in the same bands).

    Each harmonic's band (TONE_BAND wide, where the rotors' slightly different speeds put their
    tones) holds tones plus noise; the noise density is the median half-way to the next
    harmonics.
    """
    freqs, density = welch(x, fs, nperseg=min(len(x), 4096))
    df = freqs[1] - freqs[0]
    tone = noise_total = 0.0
    for h in range(1, TONE_HARMONICS + 1):
        if (h + 0.6) * bpf > HIGHEST_TONE * fs:
            break
        band = np.abs(freqs - h * bpf) < min(TONE_BAND * h, 0.3) * bpf
        beside = np.abs(np.abs(freqs - h * bpf) - 0.5 * bpf) < 0.1 * bpf
        if not band.any() or not beside.any():
            break
        tone += float(density[band].sum()) * df
        noise_total += float(np.median(density[beside])) * band.sum() * df
    tone = max(tone - noise_total, 0.0)  # summed first: per-band clipping would bias it up
    return tone, float(10 * np.log10(tone / (noise_total + 1e-30) + 1e-30))
