"""Is a rotor heard at all? Silence and toneless noise, told apart from a drone.

Every multirotor, healthy or broken, sings: its blade-pass tone and harmonics stand well above
the broadband noise around them. A file without any tone (silence, white or coloured noise,
rain, wind) holds no rotor to judge, and a model fed one still answers something; the commands
say "no rotor heard" instead.

The measure is the strongest tone between ``FMIN_HZ`` and ``FMAX_HZ``: a Welch power spectrum
in dB minus its running median over ``NEIGHBOURHOOD_HZ`` (the local noise floor; the median of
a smooth slope is its centre, so pink or brown noise scores near 0 dB). Measured when
``TONE_DB`` was set: 180 white-noise clips of 0.65 to 2 s reached at most 5.6 dB (99% below
4.9); the 331 raw Bebop 2 clips of the shared real recordings at least 5.4 dB (5 of them below
6), the 331 raw Mambo clips at least 9.2 dB; synthetic clips of every shipped airframe at least
13 dB. The line sits below every real drone clip, so an occasional white-noise clip (about 1
in 100) still passes as heard. A clip near the line is a drone drowned in noise or noise with
a hum: the flag is a caution, not a verdict on the drone.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import NamedTuple

import numpy as np
from scipy.ndimage import median_filter

from propsim.io.audio_blocks import spans
from propsim.listening.welch import segment_power, welch_density

FMIN_HZ, FMAX_HZ = 60.0, 4000.0  # where blade-pass tones and their first harmonics sit
SEGMENT_S = 0.128  # Welch segment: 7.8 Hz bins, several segments even in a 0.65 s clip
NEIGHBOURHOOD_HZ = 100.0  # half-width of the running median that estimates the noise floor
TONE_DB = 5.0  # a tone this far above its neighbourhood is a rotor (white noise: 99% below 4.9)
SILENT_RMS = 1e-5  # -100 dBFS: nothing a microphone in flight records


class Heard(NamedTuple):
    heard: bool
    tone_db: float  # strongest tone above its neighbourhood, dB (-inf when silent)
    reason: str  # why not heard; "" when heard


def rotor_heard(samples: np.ndarray, sample_rate: int) -> Heard:
    """Whether the audio holds a tone a rotor would make, and how strong the strongest is."""
    x = np.asarray(samples, dtype=np.float64).reshape(-1)
    x = x - x.mean() if len(x) else x
    rms = float(np.sqrt(np.mean(x ** 2))) if len(x) else 0.0
    if rms < SILENT_RMS:
        level = "digital silence" if rms == 0 else f"{20 * np.log10(rms):.0f} dBFS"
        return Heard(False, float("-inf"), f"silent ({level})")
    tone = strongest_tone_db(x, sample_rate)
    if tone < TONE_DB:
        return Heard(False, tone, f"no tone stands out of the noise (strongest {tone:.1f} dB "
                                  f"above its neighbourhood; a rotor gives {TONE_DB:g} or more)")
    return Heard(True, tone, "")


def strongest_tone_db(samples: np.ndarray, sample_rate: int) -> float:
    """The largest excess, in dB, of the power spectrum over its running median (FMIN..FMAX)."""
    nperseg = min(len(samples), int(SEGMENT_S * sample_rate))
    total, count = segment_power(samples, nperseg)
    return tone_excess_db(*welch_density(total / count, nperseg, sample_rate), sample_rate)


def tone_excess_db(freqs: np.ndarray, power: np.ndarray, sample_rate: int) -> float:
    """``strongest_tone_db`` of a power spectrum already measured."""
    db = 10 * np.log10(np.maximum(power, 1e-30))
    width = 2 * int(NEIGHBOURHOOD_HZ / freqs[1]) + 1
    floor = median_filter(db, width, mode="reflect")
    band = (freqs >= FMIN_HZ) & (freqs <= min(FMAX_HZ, 0.45 * sample_rate))
    return float(np.max(db[band] - floor[band])) if band.any() else float("-inf")


def rotor_heard_in_blocks(blocks: Iterable[np.ndarray], sample_rate: int) -> Heard:
    """``rotor_heard`` of the joined blocks (at least one Welch segment long), in memory of a
    block: the same Welch spectrum, its segments summed span by span. Each span holds whole
    segments on the grid of the joined audio, so none is counted twice or lost at a join."""
    nperseg = int(SEGMENT_S * sample_rate)
    step = nperseg - nperseg // 2  # welch's default overlap
    per_span = 256  # segments per span: a few MB whatever the rate
    total, count = 0.0, 0
    for span in spans(blocks, nperseg + (per_span - 1) * step, per_span * step):
        if len(span) < nperseg:
            continue  # a tail that no whole segment fits
        power, n = segment_power(span, nperseg)
        total, count = total + power, count + n
    if not count:
        return Heard(False, float("-inf"), "shorter than one Welch segment")
    tone = tone_excess_db(*welch_density(total / count, nperseg, sample_rate), sample_rate)
    if tone < TONE_DB:
        return Heard(False, tone, f"no tone stands out of the noise (strongest {tone:.1f} dB "
                                  f"above its neighbourhood; a rotor gives {TONE_DB:g} or more)")
    return Heard(True, tone, "")
