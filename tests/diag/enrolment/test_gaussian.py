"""The healthy Gaussian: distances, and the folds its held-out scores come from."""

import numpy as np
import pytest

from diag.enrolment.gaussian import (
    distances,
    fit_gaussian,
    fold_of_windows,
    one_flight_caution,
)


def test_a_window_like_the_enrolled_ones_is_near_and_a_shifted_one_far():
    rng = np.random.default_rng(0)
    healthy = rng.normal(size=(200, 16))
    g = fit_gaussian(healthy)
    near = distances(g, rng.normal(size=(50, 16)))
    far = distances(g, rng.normal(size=(50, 16)) + 3.0)
    assert np.median(near) < 6 < np.median(far)
    # Mahalanobis on standardised, near-independent dimensions: about sqrt(dim)
    assert abs(np.median(near) - 4.0) < 0.6


def test_folds_are_runs_of_recordings_or_stretches_of_time():
    recording = np.repeat(np.arange(10), 3)
    assert fold_of_windows(recording, np.zeros(30)).tolist() == np.repeat(
        [0, 0, 1, 1, 2, 2, 3, 3, 4, 4], 3).tolist()
    one = np.zeros(10, int)
    position = np.linspace(0, 1, 10)
    assert fold_of_windows(one, position).tolist() == [0, 0, 1, 1, 2, 2, 3, 3, 4, 4]
    # two flights: each is judged by a fit on the other, as a later flight will be
    assert fold_of_windows(np.repeat([0, 1], 5), position).tolist() == [0] * 5 + [2] * 5
    # a recording that gave no window is no fold: recordings 1 and 3 are the two flights
    assert len(set(fold_of_windows(np.repeat([1, 3], 5), position))) == 2


def test_one_recording_is_cautioned_and_two_are_not():
    assert "one flight enrolled" in one_flight_caution(1)
    assert one_flight_caution(2) is None


def test_the_threshold_is_never_under_a_normal_tail_at_the_rate():
    from diag.enrolment.enrol import enrolled_threshold

    few = np.linspace(-1.0, 1.0, 30)  # a short enrolment: its top 1% is its largest value
    assert enrolled_threshold(few, 0.01) == pytest.approx(few.mean() + 2.3263 * few.std(),
                                                          rel=1e-3)
    heavy = np.r_[np.zeros(990), np.full(10, 50.0)]  # a tail heavier than normal: the data's
    assert enrolled_threshold(heavy, 0.005) == 50.0  # (the normal tail would say 13.3)
