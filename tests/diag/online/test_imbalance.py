"""The shaft-order imbalance metric: causal, per hop, and louder once a blade has broken."""

import numpy as np

from diag.online.env import PropFaultEnv
from diag.online.imbalance import cancelled_orders, imbalance_per_hop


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
