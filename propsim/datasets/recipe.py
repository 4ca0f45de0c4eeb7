"""A clip's recipe: every random choice for one clip, drawn into a plain JSON-ready dict.

``sample_recipe(airframe, condition, thrust, seed)`` is the only place randomness is drawn from
the seed; ``synth.render(recipe)`` is then a pure function of the dict (audiomentations' and
scaper's idea: freeze the draw, replay it). Draws happen in a fixed order whatever the
condition, so a healthy and a damaged clip with the same seed share room, rpm, noise and gain,
and differ only by the broken blade.
"""

from __future__ import annotations

import math

import numpy as np

from propsim import __version__
from propsim.datasets.airframe import CONDITIONS, THRUST_LEVELS, Airframe
from propsim.datasets.noise_bank import NoiseMix, draw_noise_mix
from propsim.io.errors import UserError
from propsim.physics.damage import DAMAGE_KINDS, damage_fault
from propsim.physics.recording import draw_chain
from propsim.physics.rotor import (
    GRAVITY,
    INCH,
    blade_radii,
    damaged_rpm_factor,
    hover_rpm,
    imbalance_moment,
)

RECIPE_VERSION = 1
# Steps added after version 1 draw from their own child streams of the clip seed, so the draws
# of every earlier step, and so the clips of existing airframes, stay what they were.
DAMAGE_STREAM = 1
RECORDING_STREAM = 2
NOISE_STREAM = 3


def rotor_positions(frame: Airframe) -> np.ndarray:
    """Rotor hub positions in the body frame, metres, shape (count, 3). Coaxial: the upper
    rotors of the count / 2 arms first, then the lower ones in the same order."""
    r = frame.rotors
    arms = r.count // 2 if r.layout == "coaxial" else r.count
    first = 0.0 if r.layout == "plus" else np.pi / arms
    angles = first + 2 * np.pi * np.arange(arms) / arms
    hubs = np.stack([r.arm_length_m * np.cos(angles), r.arm_length_m * np.sin(angles),
                     np.full(arms, r.height_m)], axis=1)
    if r.layout != "coaxial":
        return hubs
    drop = r.coaxial.spacing * frame.propeller.diameter_in * INCH
    return np.concatenate([hubs, hubs - np.array([0.0, 0.0, drop])])


def coaxial_pairs(frame: Airframe) -> list[list[int]]:
    """(upper, lower) rotor indices of each coaxial arm; none for other layouts."""
    if frame.rotors.layout != "coaxial":
        return []
    arms = frame.rotors.count // 2
    return [[i, arms + i] for i in range(arms)]


def sample_recipe(frame: Airframe, condition: str, thrust: str, seed: int,
                  duration_s: float = 6.0, fault_onset_s: float | None = None,
                  damaged_length_in: float | None = None,
                  thrust_profile: list | None = None, noise: NoiseMix | None = None) -> dict:
    """Draw one clip's recipe. ``damaged_length_in`` overrides the condition's broken length.

    ``thrust_profile`` makes the thrust command move during the clip: a list of
    ``(time_s, level)`` breakpoints, level a name from THRUST_LEVELS, with linear ramps between
    them and holds before the first and after the last. ``thrust`` is then the level that the
    recipe's nominal rpm refers to. ``noise`` mixes a real (or synthetic) noise file into the
    clip at a drawn SNR (propsim/datasets/noise_bank.py).
    """
    _check_request(frame, condition, thrust, duration_s, fault_onset_s, damaged_length_in)
    rpm_profile = _rpm_profile(frame, thrust, thrust_profile)
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    v, env, mic = frame.variation, frame.environment, frame.microphone
    n = frame.rotors.count

    spread = rng.normal(0.0, v.rotor_spread_pct / 100, n)
    faulty_rotor = int(rng.integers(n))
    draws = {
        "wind_pct": rng.uniform(*v.wind_pct),
        "residual_imbalance_db": rng.uniform(*v.residual_imbalance_db, size=n).tolist(),
        "broadband_db": rng.uniform(*v.broadband_db),
        "snr_db": rng.uniform(*frame.background.snr_db),
        "level_dbfs": rng.uniform(*v.level_dbfs),
    }
    mic_jitter = rng.uniform(-mic.jitter_m, mic.jitter_m, 3)
    altitude = rng.uniform(*env.altitude_m)
    room_size = rng.uniform(env.room_min_m, env.room_max_m)
    rt60 = rng.uniform(*env.rt60_s)
    place = rng.uniform(0.0, 1.0, 2)
    waveform_seed = int(rng.integers(2**63))

    body = rotor_positions(frame)
    centre = np.array([0.0, 0.0, altitude])
    room = None
    if env.kind == "room":
        margin = _horizontal_margin(frame)
        centre[:2] = margin + place * (room_size[:2] - 2 * margin)
        room = {"size_m": room_size.tolist(), "rt60_s": rt60, "max_order": env.max_order}
    if mic.mount == "body":
        mic_pos = centre + np.array(mic.position_m) + mic_jitter
    else:
        mic_pos = np.array([centre[0], centre[1], 0.0]) + np.array(mic.position_m) + mic_jitter

    level = getattr(frame.thrust, thrust)
    weight_n = frame.mass_kg * GRAVITY
    prop = frame.propeller
    rpm_nominal = hover_rpm(level * weight_n / n, prop.diameter_in, prop.thrust_coefficient)
    rpm_reference = hover_rpm(weight_n / n, prop.diameter_in, prop.thrust_coefficient)
    imbalance = draws.pop("residual_imbalance_db")
    own = frame.unevenness
    if own is not None:  # the drone's own, on every flight; the draws above still happen, so
        spread = spread + np.asarray(own.rpm_trim_pct) / 100  # every later draw stays the same
        imbalance = list(own.blade_mismatch_db)
    rotors = [{"position_m": (centre + p).tolist(), "rpm": rpm_nominal * (1 + s),
               "residual_imbalance_db": r}
              for p, s, r in zip(body, spread, imbalance)]
    if own is not None:  # absent without one: recipe as before
        for index, rotor in enumerate(rotors):
            rotor["blade_gains"], rotor["imbalance_phase"] = own_blades(own, index, prop.blades)
    pairs = coaxial_pairs(frame)
    for _, lower in pairs:  # in the upper one's slipstream: faster for its share of thrust
        rotors[lower]["rpm"] *= frame.rotors.coaxial.lower_rpm_factor

    length = (damaged_length_in if damaged_length_in is not None
              else frame.damaged_length_in(condition) if condition in CONDITIONS else None)
    fault = None if length is None else fault_physics(frame, faulty_rotor, length, fault_onset_s)
    if condition in DAMAGE_KINDS:
        fault = _damage(frame, condition, faulty_rotor, fault_onset_s, seed)
    later = {}
    if frame.recording is not None:  # absent for an airframe without one: recipe as before
        later["recording"] = draw_chain(frame.recording, step_rng(seed, RECORDING_STREAM))
    if pairs:  # absent for other layouts: recipe as before
        later["coaxial"] = {"pairs": pairs,
                            "interaction_db": frame.rotors.coaxial.interaction_db}
    if noise is not None:  # absent without a noise bank: recipe as before
        later["noise_mix"] = draw_noise_mix(noise.bank, noise.snr_db, duration_s,
                                            step_rng(seed, NOISE_STREAM))
    return {
        "recipe_version": RECIPE_VERSION, "propsim_version": __version__,
        "airframe": frame.name, "condition": condition, "thrust": thrust, "seed": int(seed),
        "duration_s": float(duration_s), "sample_rate": frame.sample_rate,
        "blades": prop.blades, "diameter_in": prop.diameter_in,
        "envelope_decay": prop.harmonic_decay, "motor_poles": frame.motor.poles,
        "motor_tone_db": frame.motor.tone_level_db, "pwm_hz": frame.motor.pwm_hz,
        "pwm_db": frame.motor.pwm_level_db, "rpm_wander_pct": v.rpm_wander_pct,
        "harmonic_jitter_db": v.harmonic_jitter_db, "rpm_reference": rpm_reference,
        "rotors": rotors, "rpm_profile": rpm_profile, "fault": fault,
        "faulty_rotor": None if fault is None else faulty_rotor,
        "microphone_m": mic_pos.tolist(), "room": room,
        "noise_colour": frame.background.colour, "waveform_seed": waveform_seed, **draws,
        **later,
    }


def own_blades(own, rotor: int, blades: int) -> tuple[list[float], float]:
    """Rotor ``rotor``'s blades, fixed for the airframe: each blade's share of the tone (1 plus
    its mismatch times a pattern drawn once from ``pattern_seed``, as synth draws one per clip
    for an airframe without its own), and the angle of its mass imbalance to that pattern."""
    pattern = np.random.default_rng(np.random.SeedSequence(own.pattern_seed,
                                                           spawn_key=(rotor,)))
    mismatch = 10 ** (own.blade_mismatch_db[rotor] / 20)
    gains = 1 + mismatch * pattern.standard_normal(blades)
    return gains.tolist(), float(pattern.uniform(0.0, 2 * np.pi))


def fault_physics(frame: Airframe, rotor: int, length_in: float,
                  onset_s: float | None) -> dict:
    """The broken blade's physics: its radii, the faster spin, the once-per-turn imbalance."""
    prop = frame.propeller
    radius = prop.diameter_in / 2
    radii = blade_radii(prop.diameter_in, prop.blades, length_in)
    # imbalance_db is the level of prop_a's once-per-turn tone; other lengths scale by moment.
    reference = imbalance_moment(blade_radii(prop.diameter_in, prop.blades, frame.damage.prop_a_in),
                                 radius)
    imbalance = 10 ** (frame.damage.imbalance_db / 20) * imbalance_moment(radii, radius) / reference
    return {"rotor": rotor, "length_in": float(length_in), "onset_s": onset_s,
            "blade_radii_in": radii.tolist(), "rpm_factor": damaged_rpm_factor(radii, radius),
            "imbalance": float(imbalance), "response_s": 0.1}


def step_rng(seed: int, stream: int) -> np.random.Generator:
    """The random stream of one later recipe step, independent of every other."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(stream,)))


def _damage(frame: Airframe, kind: str, rotor: int, onset_s: float | None, seed: int) -> dict:
    """One of propsim.physics.damage's kinds, its severity drawn from the airframe's range."""
    rng = step_rng(seed, DAMAGE_STREAM)
    severity = rng.uniform(*getattr(frame.severity, kind))
    return damage_fault(frame, kind, severity, rotor, onset_s, rng)


def _rpm_profile(frame: Airframe, thrust: str, profile: list | None) -> list | None:
    """Breakpoints ``[time_s, rpm factor]``: rpm grows as the square root of thrust."""
    if profile is None:
        return None
    base = getattr(frame.thrust, thrust)
    out = []
    for point in profile:
        time_s, level = point
        if level not in THRUST_LEVELS:
            raise UserError(f"thrust profile: unknown thrust level {level!r}; "
                            f"use one of {', '.join(THRUST_LEVELS)}")
        if out and time_s < out[-1][0]:
            raise UserError(f"thrust profile: times must not go back, {time_s} after {out[-1][0]}")
        out.append([float(time_s), math.sqrt(getattr(frame.thrust, level) / base)])
    return out


def _horizontal_margin(frame: Airframe) -> float:
    """Closest the body centre may come to a wall: rotors and microphone stay inside."""
    mic_xy = math.hypot(*frame.microphone.position_m[:2]) + frame.microphone.jitter_m * math.sqrt(2)
    return max(frame.rotors.arm_length_m, mic_xy) + 0.1


def _check_request(frame, condition, thrust, duration_s, onset_s, length_in):
    if condition not in CONDITIONS + DAMAGE_KINDS:
        raise UserError(f"condition: unknown condition {condition!r}; "
                        f"use one of {', '.join(CONDITIONS + DAMAGE_KINDS)}")
    if thrust not in THRUST_LEVELS:
        raise UserError(f"thrust: unknown thrust level {thrust!r}; "
                        f"use one of {', '.join(THRUST_LEVELS)}")
    if not duration_s > 0:
        raise UserError(f"duration: must be greater than 0 seconds, got {duration_s}")
    if onset_s is not None and not 0 <= onset_s < duration_s:
        raise UserError(f"fault onset: must lie inside the clip, 0 <= onset < {duration_s} s, "
                        f"got {onset_s}")
    if onset_s is not None and condition == "healthy" and length_in is None:
        raise UserError("fault onset: a healthy clip has no fault; "
                        "use a fault condition such as prop_a")
    if length_in is not None and condition in DAMAGE_KINDS:
        raise UserError(f"damaged length: applies to a broken blade (prop_a, prop_b), "
                        f"not to {condition}")
    d = frame.propeller.diameter_in
    if length_in is not None and not d / 2 < length_in < d:
        raise UserError(f"damaged length: must be shorter than the healthy {d} in and longer "
                        f"than {d / 2} in, got {length_in}")
