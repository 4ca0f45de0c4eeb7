"""A broken blade's sound added to a real recording of a healthy drone.

Most users own healthy recordings only. This module gives them faulty stand-ins: the rpm is
heard in the recording (``propsim.rpm``), and the tones of one rotor with a broken blade are
added at that rate, with the same physics that ``synth`` renders (``recipe.fault_physics``:
the faster spin, the unequal blade loading, the once-per-turn imbalance). The added rotor is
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

from .airframe import Airframe
from .errors import UserError
from .recipe import fault_physics
from .rotor import blade_thrust_share
from .rpm import track_rpm
from .synth import HIGHEST_TONE, TABLE_SIZE, RevolutionLookup, tone_table

LEVEL_DB = (-6.0, 3.0)  # the broken rotor's blade-pass tone re one rotor heard in the clip
TRACK_FRAME_S, TRACK_HOP_S = 0.5, 0.1  # the heard rpm follows the clip at this resolution
TONE_BAND = 0.03  # relative half-width of the band that holds the rotors' blade-pass tones
MIN_TONE_DB = 3.0  # a blade-pass tone weaker than this above the noise is not heard


def draw_injection(frame: Airframe, condition: str, rng: np.random.Generator) -> dict:
    """The injection's parameters: ``frame``'s broken blade for ``condition`` (prop_a or
    prop_b), a level and the tone phases. ``frame`` should be the drone's twin or an airframe
    with the same propellers."""
    length = frame.damaged_length_in(condition) if condition in ("prop_a", "prop_b") else None
    if length is None:
        raise UserError(f"condition: faults to inject are prop_a or prop_b, got {condition!r}")
    fault = fault_physics(frame, 0, length, None)
    return {"condition": condition, "airframe": frame.name, "blades": frame.propeller.blades,
            "rotors": frame.rotors.count, "diameter_in": frame.propeller.diameter_in,
            "envelope_decay": frame.propeller.harmonic_decay, "motor_poles": frame.motor.poles,
            "motor_tone_db": frame.motor.tone_level_db,
            "harmonic_jitter_db": frame.variation.harmonic_jitter_db,
            "blade_radii_in": fault["blade_radii_in"], "rpm_factor": fault["rpm_factor"],
            "imbalance": fault["imbalance"], "level_db": float(rng.uniform(*LEVEL_DB)),
            "phase_seed": int(rng.integers(2**63))}


def inject(samples: np.ndarray, fs: int, injection: dict) -> tuple[np.ndarray, dict]:
    """``samples`` with the broken rotor added; also what was heard (rpm, tone level).

    Raises UserError when no blade-pass tone is heard: there is no rate to put the fault at.
    """
    x = np.asarray(samples, dtype=np.float64)
    blades = injection["blades"]
    heard = track_rpm(x, fs, blades, TRACK_FRAME_S, TRACK_HOP_S)
    amplitude, tone_db = _rotor_tone_amplitude(x, fs, heard.median_bpf_hz, injection["rotors"])
    if tone_db < MIN_TONE_DB:
        raise UserError(f"no blade-pass tone heard ({tone_db:.1f} dB above the noise at "
                        f"{heard.median_bpf_hz:.0f} Hz): nowhere to put a fault")
    times = np.arange(len(x)) / fs
    shaft_hz = np.interp(times, heard.times_s, heard.rpm / 60) * injection["rpm_factor"]
    rotor = _broken_rotor(shaft_hz, fs, injection)
    gain = amplitude * injection["rpm_factor"] ** 2 * 10 ** (injection["level_db"] / 20)
    out = np.clip(x + gain * rotor, -1.0, 1.0)
    return out.astype(np.float32), {"heard_rpm": round(heard.median_rpm, 2),
                                    "bpf_tone_db": round(tone_db, 2)}


def _broken_rotor(shaft_hz: np.ndarray, fs: int, injection: dict) -> np.ndarray:
    """One rotor's tones with the broken blade, scaled to a blade-pass tone of amplitude 1."""
    rng = np.random.default_rng(injection["phase_seed"])
    blades = injection["blades"]
    orders = np.arange(1, int(HIGHEST_TONE * fs / shaft_hz.max()) + 1)
    phases = np.exp(2j * np.pi * rng.uniform(size=len(orders) + 4))
    jitter = 10 ** (rng.normal(0.0, injection["harmonic_jitter_db"], len(orders)) / 20)
    share = blade_thrust_share(np.array(injection["blade_radii_in"]), injection["diameter_in"] / 2)
    table = tone_table(injection, share, orders, phases, jitter, injection["imbalance"])
    bpf_amplitude = np.abs(np.fft.rfft(table[:-1])[blades]) * 2 / TABLE_SIZE
    turns = np.cumsum(shaft_hz) / fs + rng.uniform()
    return RevolutionLookup(turns).read(table) / bpf_amplitude


def _rotor_tone_amplitude(x: np.ndarray, fs: int, bpf: float, rotors: int) -> tuple[float, float]:
    """(amplitude of one rotor's blade-pass tone, the tone's dB above the noise near it).

    The rotors' tones sit within TONE_BAND of the heard BPF; their power, less the noise
    density there, is shared by ``rotors`` incoherent sources: A = sqrt(2 P / rotors).
    """
    freqs, density = welch(x, fs, nperseg=min(len(x), 4096))
    df = freqs[1] - freqs[0]
    band = np.abs(freqs / bpf - 1) < TONE_BAND
    beside = (np.abs(freqs / bpf - 1) > 2 * TONE_BAND) & (np.abs(freqs / bpf - 1) < 0.3)
    noise = float(np.median(density[beside])) if beside.any() else 0.0
    tone = max(float(density[band].sum() - noise * band.sum()) * df, 0.0)
    snr_db = 10 * np.log10(tone / (noise * band.sum() * df + 1e-30) + 1e-30)
    return float(np.sqrt(2 * tone / rotors)), float(snr_db)
