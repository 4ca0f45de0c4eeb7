"""The shaft lines (diag.core.shaft_lines), checked by their physics: a line's prominence is its
level over the spectrum around it, lines 3 Hz apart stay apart, and a colouring of the whole
band leaves the prominences where they were."""

import numpy as np
from scipy import signal

from diag.core.shaft_lines import ORDER_STEP, line_prominence, order_grid

FS = 16000
BLADES = 2
SHAFT_HZ = 55.0  # a blade-pass tone of 110 Hz


def _rotors(once_per_turn_db=(-30.0, -30.0), offset_hz=3.0, seed=0):
    """Two rotors 3 Hz apart at the blade-pass tone, each with a once-per-turn line
    ``once_per_turn_db`` under its blade-pass tone, over a white floor."""
    t = np.arange(FS) / FS
    rng = np.random.default_rng(seed)
    x = 1e-3 * rng.standard_normal(FS)
    for rotor, line_db in enumerate(once_per_turn_db):
        shaft = SHAFT_HZ + rotor * offset_hz / BLADES
        for harmonic in (1, 2):
            x += np.sin(2 * np.pi * harmonic * BLADES * shaft * t + rng.uniform(0, 6.3)) / harmonic
        x += 10 ** (line_db / 20) * np.sin(2 * np.pi * shaft * t + rng.uniform(0, 6.3))
    return x


def _cell(order: float) -> int:
    return int(np.argmin(np.abs(order_grid(BLADES) - order)))


def test_a_louder_once_per_turn_line_rises_by_its_own_decibels():
    quiet = line_prominence(_rotors(), FS, BLADES)
    louder = line_prominence(_rotors(once_per_turn_db=(-24.0, -30.0)), FS, BLADES)
    rise = louder[_cell(1.0)] - quiet[_cell(1.0)]
    assert 4.5 < rise < 7.5  # 6 dB, give or take the second rotor's line beside it
    assert quiet[_cell(1.0)] > 15.0  # a line 30 dB under the tone stands far over the floor
    assert abs(louder[_cell(1.5)] - quiet[_cell(1.5)]) < 2.0  # where no line is, nothing moves


def test_lines_three_hertz_apart_stay_apart():
    # The blade-pass tones of the two rotors (110 and 113 Hz): at half-hertz bins each is a
    # peak of its own, with a dip between them that 7.8 Hz bins would fill.
    x = _rotors(offset_hz=3.0)
    size = 2 * len(x)
    freqs = np.fft.rfftfreq(size, 1 / FS)
    db = 10 * np.log10(np.abs(np.fft.rfft(x * np.hanning(len(x)), size)) ** 2 + 1e-20)
    at = lambda hz: db[np.argmin(np.abs(freqs - hz))]  # noqa: E731
    assert at(110.0) - at(111.5) > 10.0 and at(113.0) - at(111.5) > 10.0
    assert ORDER_STEP * SHAFT_HZ <= 1.5  # the grid is finer than the lines' spacing


def test_a_colouring_of_the_whole_band_leaves_the_prominences():
    x = _rotors()
    b, a = signal.butter(1, 150.0, btype="highpass", fs=FS)  # a small microphone's roll-off:
    tilted = signal.lfilter(b, a, x)  # the once-per-turn line 8 dB down against the tones
    plain, coloured = line_prominence(x, FS, BLADES), line_prominence(tilted, FS, BLADES)
    for order in (1.0, 2.0, 3.0):  # the once-per-turn line and both blade-pass harmonics
        assert abs(coloured[_cell(order)] - plain[_cell(order)]) < 1.5
