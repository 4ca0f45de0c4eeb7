"""The threshold sweep's shortcut (``rules.first_alarms``,
``latency_sweep.sweep_alarm_times``) gives exactly the hops that replaying each threshold one
by one gives."""

import numpy as np
import pytest

from diag.online.latency_sweep import alarm_times, sweep_alarm_times
from diag.online.rules import Cusum, KOfN, default_thresholds, first_alarms, replay


def _ps(seed: int, n: int = 300) -> np.ndarray:
    rng = np.random.default_rng(seed)
    p = 1 / (1 + np.exp(-rng.normal(-3, 3, n)))
    p[:9] = np.nan  # window not full yet
    p[rng.random(n) < 0.3] = np.nan  # hops skipped (every_n_hops)
    return p


@pytest.mark.parametrize("rule", [Cusum(drift=-1.0), Cusum(drift=2.0), KOfN(2, 3)])
def test_first_alarms_equal_replay_threshold_by_threshold(rule):
    grid = default_thresholds(rule)
    for seed in range(20):
        ps = _ps(seed)
        expected = [replay(rule.with_threshold(t), ps) for t in grid]
        assert first_alarms(rule, ps, grid).tolist() == [-1 if e is None else e
                                                         for e in expected]


def test_first_alarms_of_a_flight_never_judged_are_none():
    assert first_alarms(Cusum(), np.full(5, np.nan), [1.0, 2.0]).tolist() == [-1, -1]


def test_sweep_alarm_times_equal_alarm_times_per_threshold():
    flights = [{"p": _ps(s), "hop_samples": 1600, "sample_rate": 16000} for s in range(10)]
    rule, grid = Cusum(drift=1.0), default_thresholds(Cusum())
    swept = sweep_alarm_times(flights, rule, grid)
    assert swept == [alarm_times(flights, rule.with_threshold(t)) for t in grid]
