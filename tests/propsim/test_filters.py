"""The renderer's own filter designs and sums, against the scipy and numpy functions they stand
in for (propsim/physics/filters.py, propsim/physics/recording.py, propsim/physics/room.py)."""

import numpy as np
import pytest
from scipy import signal

from propsim.physics.filters import ZeroPhase, butterworth_sos
from propsim.physics.recording import moving_mean
from propsim.physics.room import summed_convolution

FS = 16000


@pytest.mark.parametrize("order, cutoff, kind", [(2, 50.0, "highpass"), (2, 300.0, "highpass"),
                                                 (6, 3400.0, "lowpass"), (6, 7600.0, "lowpass"),
                                                 (4, 1000.0, "lowpass")])
def test_butterworth_sections_have_scipys_response(order, cutoff, kind):
    ours = butterworth_sos(order, cutoff, kind, FS)
    theirs = signal.butter(order, cutoff, kind, fs=FS, output="sos")
    freqs, h_ours = signal.sosfreqz(ours, 2048, fs=FS)
    _, h_theirs = signal.sosfreqz(theirs, 2048, fs=FS)
    assert np.max(np.abs(h_ours - h_theirs)) < 1e-9
    at_cutoff = np.interp(cutoff, freqs, np.abs(h_ours))
    assert 20 * np.log10(at_cutoff) == pytest.approx(-3.01, abs=0.05)


@pytest.mark.parametrize("order, cutoff, kind, problem", [
    (3, 100.0, "lowpass", "even"), (0, 100.0, "lowpass", "even"),
    (2, 9000.0, "lowpass", "cutoff"), (2, 100.0, "bandpass", "kind")])
def test_butterworth_refuses_what_it_cannot_design(order, cutoff, kind, problem):
    with pytest.raises(ValueError, match=problem):
        butterworth_sos(order, cutoff, kind, FS)


@pytest.mark.parametrize("n, window", [(20000, 800), (801, 800), (999, 7), (11, 4), (50, 1)])
def test_moving_mean_is_the_same_convolution(n, window):
    x = np.square(np.random.default_rng(n).standard_normal(n))
    x[: n // 3] = 0.0  # a silent stretch: the running sum must not go negative there
    got = moving_mean(x, window)
    assert got.shape == (n,) and np.all(got >= 0)
    np.testing.assert_allclose(got, np.convolve(x, np.ones(window) / window, "same"),
                               rtol=0, atol=1e-12)


def test_summed_convolution_is_the_sum_of_full_convolutions():
    rng = np.random.default_rng(3)
    signals = [rng.standard_normal(1000).astype(np.float32) for _ in range(3)]
    responses = [rng.standard_normal(n) for n in (50, 300, 1)]
    want = np.zeros(1000 + 300 - 1)
    for s, h in zip(signals, responses):
        full = np.convolve(s.astype(np.float64), h)
        want[: len(full)] += full
    np.testing.assert_allclose(summed_convolution(signals, responses), want, atol=1e-9)


@pytest.mark.parametrize("sos", [signal.butter(2, 10.0, "highpass", fs=FS, output="sos"),
                                 butterworth_sos(6, 3000.0, "lowpass", FS)])
def test_zero_phase_is_sosfiltfilt_bit_for_bit(sos):
    x = np.random.default_rng(5).standard_normal(3000) * np.exp(-np.arange(3000) / 500)
    filtered = ZeroPhase(sos)
    assert np.array_equal(filtered(x), signal.sosfiltfilt(sos, x))
    with pytest.raises(ValueError, match="too short"):
        filtered(x[: filtered.edge])
