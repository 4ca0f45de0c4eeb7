"""Field baselines: the statistics are the textbook recursions, and the sweep reads them right."""

import numpy as np
import pytest

from diag.online import field_baselines as fb


def _loop_page_hinkley(z, delta):
    # The online recursion, one value at a time (as river's PageHinkley, alpha 1, mode "up").
    mean, m, low, out = 0.0, 0.0, 0.0, []
    for i, v in enumerate(z, 1):
        mean += (v - mean) / i
        m += v - mean - delta
        low = min(low, m)
        out.append(m - low)
    return np.array(out)


def _loop_cusum(z, k):
    s, out = 0.0, []
    for v in z:
        s = max(0.0, s + v - k)
        out.append(s)
    return np.array(out)


def test_vectorised_statistics_equal_the_online_recursions():
    z = np.random.default_rng(0).normal(size=300) + np.r_[np.zeros(200), 2 * np.ones(100)]
    np.testing.assert_allclose(fb.page_hinkley_statistic(z), _loop_page_hinkley(z, fb.PH_DELTA),
                               atol=1e-9)
    np.testing.assert_allclose(fb.cusum_statistic(z), _loop_cusum(z, fb.CUSUM_K), atol=1e-9)


def test_px4_lowpass_has_a_five_second_time_constant():
    hop_s = 0.1
    step = np.r_[0.0, np.ones(int(30 / hop_s))]
    y = fb.px4_statistic(step, hop_s)
    at_tau = y[int(fb.LOWPASS_TAU_S / hop_s)]
    assert at_tau == pytest.approx(1 - np.exp(-1), abs=0.01)


def _flight(x, onset=None):
    return {"imbalance_db": np.asarray(x, float), "onset_s": onset, "hop_samples": 1600,
            "sample_rate": 16000}


def test_alarm_times_are_hop_ends_and_nan_hops_are_not_judged():
    healthy = _flight([np.nan] * 5 + [-20.0] * 95)
    broken = _flight([np.nan] * 5 + [-20.0] * 45 + [0.0] * 50, onset=5.0)
    scale = fb.standardiser([healthy, broken])
    assert scale[0] == pytest.approx(-20.0) and scale[1] == pytest.approx(1e-6)  # within-flight
    stats = [fb.statistics("px4_imbalance", f, scale) for f in (healthy, broken)]
    alarms = fb.alarm_times([healthy, broken], stats, -10.0)
    assert alarms[0] is None
    # the low-pass crosses half way about tau * ln 2 = 3.5 s after the step at hop 50
    assert 5.0 + 3.0 < alarms[1] < 5.0 + 4.0
    assert all(len(judged) == 95 and judged[0] == 5 for judged, _ in stats)


def test_grid_holds_a_threshold_that_never_fires_on_calibration():
    flights = [_flight([np.nan] + list(np.linspace(-20, -5, 99)))]
    stats = [fb.statistics("px4_imbalance", f, (0.0, 1.0)) for f in flights]
    grid = fb.threshold_grid(stats)
    assert fb.alarm_times(flights, stats, grid[-1]) == [None]
    assert fb.alarm_times(flights, stats, grid[0])[0] is not None


def test_cusum_judges_a_flight_against_its_own_take_off_level():
    loud_but_healthy = _flight([np.nan] + [-8.0] * 99)  # louder than the fleet, but steady
    scale = (-20.0, 1.0)
    _, s = fb.statistics("cusum_orders", loud_but_healthy, scale)
    assert s.max() == 0.0
