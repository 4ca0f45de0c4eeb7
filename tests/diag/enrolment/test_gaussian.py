"""The healthy Gaussian: distances, honest held-out scores, and the folds they come from."""

import numpy as np
import pytest

from diag.enrolment.gaussian import (
    FOLDS,
    distances,
    fit_gaussian,
    fold_of_windows,
    held_out_distances,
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


def test_held_out_scores_are_higher_than_the_fitted_ones():
    """Scored by a Gaussian that saw it, a window looks closer than a new one would: the
    threshold must come from windows the fit never saw."""
    rng = np.random.default_rng(1)
    x = rng.normal(size=(60, 40))  # fewer windows than a minute gives, per dimension
    folds = np.arange(60) * FOLDS // 60
    inside = distances(fit_gaussian(x), x)
    held = held_out_distances(x, folds, x, folds)
    assert np.mean(held > inside) > 0.9
    assert np.all(np.isfinite(held))


def test_folds_are_runs_of_recordings_or_stretches_of_time():
    recording = np.repeat(np.arange(10), 3)
    assert fold_of_windows(recording, np.zeros(30)).tolist() == np.repeat(
        [0, 0, 1, 1, 2, 2, 3, 3, 4, 4], 3).tolist()
    one = np.zeros(10, int)
    position = np.linspace(0, 1, 10)
    assert fold_of_windows(one, position).tolist() == [0, 0, 1, 1, 2, 2, 3, 3, 4, 4]


def test_the_threshold_is_never_under_a_normal_tail_at_the_rate():
    from diag.enrolment.enrol import enrolled_threshold

    few = np.linspace(-1.0, 1.0, 30)  # a short enrolment: its top 1% is its largest value
    assert enrolled_threshold(few, 0.01) == pytest.approx(few.mean() + 2.3263 * few.std(),
                                                          rel=1e-3)
    heavy = np.r_[np.zeros(990), np.full(10, 50.0)]  # a tail heavier than normal: the data's
    assert enrolled_threshold(heavy, 0.005) == 50.0  # (the normal tail would say 13.3)
