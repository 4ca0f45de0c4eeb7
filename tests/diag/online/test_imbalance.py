"""The shaft-order imbalance metric: causal, per hop, and louder once a blade has broken."""

import numpy as np
import pytest

from diag.online import imbalance
from diag.online.env import PropFaultEnv
from diag.online.imbalance import cancelled_orders, imbalance_per_hop
from propsim.listening.rpm import estimate_bpf


def test_cancelled_orders_are_those_not_a_multiple_of_the_blade_count():
    assert list(cancelled_orders(2)) == [1, 3, 5, 7, 9]
    assert list(cancelled_orders(3)) == [1, 2, 4, 5, 7, 8, 10, 11, 13]


def test_metric_rises_after_a_break_and_never_reads_ahead():
    env = PropFaultEnv(airframes=("quad_a",), flight_s=8.0, fault_probability=1.0,
                       onset_window=(0.4, 0.5))
    env.reset(seed=2)
    flight = env.unwrapped.flight
    x = np.clip(flight.samples, -1, 1)
    metric = imbalance_per_hop(x, flight.sample_rate, flight.recipe["blades"], env.hop_samples)
    assert len(metric) == env.hops_per_flight and np.isnan(metric[:9]).all()
    onset_hop = int(flight.onset_s / env.hop_s)
    before, after = metric[9:onset_hop], metric[onset_hop + 12:]
    assert np.nanmedian(after) > np.nanmedian(before) + 3  # dB
    # the first half alone gives the same values (the shaft rate settled the same way)
    half = len(x) // 2
    early = imbalance_per_hop(x[:half], flight.sample_rate, flight.recipe["blades"],
                              env.hop_samples)
    np.testing.assert_allclose(early[9:30], metric[9:30])


@pytest.mark.slow
def test_metric_up_to_a_hop_does_not_change_when_later_audio_does():
    # After 3 s the flight is replaced by a loud comb at 0.6x its blade-pass frequency, which
    # moves a shaft rate settled on the whole flight's mean spectrum (to 0.6x from the start).
    env = PropFaultEnv(airframes=("quad_a",), flight_s=8.0, fault_probability=0.0)
    env.reset(seed=4)
    flight = env.unwrapped.flight
    x = np.clip(flight.samples, -1, 1)
    fs, blades, hop = flight.sample_rate, flight.recipe["blades"], env.hop_samples
    cut_hop = 30
    start = (cut_hop + 1) * hop
    bpf = estimate_bpf(x[:start], fs)
    t = np.arange(len(x) - start) / fs
    other = x.copy()
    other[start:] = 0.5 * sum(np.sin(2 * np.pi * h * 0.6 * bpf * t) / h for h in range(1, 6))
    metric, changed = (imbalance_per_hop(a, fs, blades, hop) for a in (x, other))
    np.testing.assert_array_equal(changed[: cut_hop + 1], metric[: cut_hop + 1])
    assert not np.allclose(changed[cut_hop + 12:], metric[cut_hop + 12:])


def test_the_spectrum_cut_above_the_bands_changes_no_value(monkeypatch):
    env = PropFaultEnv(airframes=("quad_a",), flight_s=4.0, fault_probability=1.0,
                       onset_window=(0.5, 0.6))
    env.reset(seed=5)
    flight = env.unwrapped.flight
    x, fs, blades = np.clip(flight.samples, -1, 1), flight.sample_rate, flight.recipe["blades"]
    cut = imbalance_per_hop(x, fs, blades, env.hop_samples)
    monkeypatch.setattr(imbalance, "_bins_needed", lambda freqs, shaft, top: len(freqs))
    whole = imbalance_per_hop(x, fs, blades, env.hop_samples)
    assert np.isfinite(cut[9:]).all()
    np.testing.assert_array_equal(cut, whole)  # bit for bit, not merely close
