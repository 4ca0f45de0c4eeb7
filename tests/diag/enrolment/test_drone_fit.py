"""What enrolment fits of one drone: honest held-out scores, and a stand-in head that points
the way the stand-ins move the embedding."""

import numpy as np
from sklearn.metrics import roc_auc_score

from diag.enrolment.drone_fit import (
    calibration_terms,
    fit_drone,
    held_out_terms,
    raw_terms,
    term_weights,
)
from diag.enrolment.gaussian import FOLDS, distances, fit_gaussian


def test_held_out_scores_are_higher_than_the_fitted_ones():
    """Scored by a fit that saw it, a window looks closer than a new one would: the threshold
    must come from windows the fit never saw."""
    rng = np.random.default_rng(1)
    x = rng.normal(size=(60, 40))  # fewer windows than a minute gives, per dimension
    folds = np.arange(60) * FOLDS // 60
    inside = distances(fit_gaussian(x), x)
    [held] = held_out_terms(x, folds, x[:0], folds[:0], [(x, np.zeros(60), folds)])
    assert np.mean(held[:, 0] > inside) > 0.9
    assert np.all(np.isfinite(held))
    assert np.all(held[:, 2] == 0.0)  # no stand-ins: the head adds nothing


def test_the_head_scores_held_out_stand_ins_above_held_out_healthy_windows():
    """Stand-ins move a few dimensions of the embedding; judged by heads fitted without their
    fold, they score above the healthy windows, far better than by the distance, which hears
    every direction alike."""
    rng = np.random.default_rng(2)
    healthy = rng.normal(size=(100, 64))
    faulty = rng.normal(size=(100, 64))
    faulty[:, :4] += 1.5  # a shift of 1.5 spreads in 4 of 64 dimensions
    folds = np.arange(100) * FOLDS // 100
    none = np.zeros(100)
    held, broken = held_out_terms(healthy, folds, faulty, folds,
                                  [(healthy, none, folds), (faulty, none, folds)])
    labels = np.r_[np.zeros(100), np.ones(100)]
    head = roc_auc_score(labels, np.r_[held[:, 2], broken[:, 2]])
    distance = roc_auc_score(labels, np.r_[held[:, 0], broken[:, 0]])
    assert head > 0.9 and head > distance + 0.15  # a direction, where the distance hears all
    assert np.all(held[:, 1] == 0) and np.all(broken[:, 1] == 0)


def test_raw_terms_are_distance_log_odds_and_head_in_that_order():
    rng = np.random.default_rng(3)
    healthy, faulty = rng.normal(size=(80, 8)), rng.normal(size=(80, 8)) + 0.5
    fit = fit_drone(healthy, faulty)
    rows = rng.normal(size=(5, 8))
    terms = raw_terms(fit, rows, np.arange(5.0))
    assert np.allclose(terms[:, 0], distances(fit.gaussian, rows))
    assert terms[:, 1].tolist() == [0.0, 1.0, 2.0, 3.0, 4.0]
    z = (rows - fit.gaussian.centre) / fit.gaussian.scale
    assert np.allclose(terms[:, 2], z @ fit.direction + fit.offset)
    assert np.all(fit.direction[:8] > 0)  # every dimension moved up: the head points up


def test_one_flight_leaves_the_distance_out_and_two_keep_it():
    assert term_weights(1).tolist() == [0.0, 1.0, 1.0]
    assert term_weights(2).tolist() == [1.0, 1.0, 1.0]


def test_one_flight_is_calibrated_on_its_noise_copies_too():
    raw, noisy = np.zeros((10, 3)), np.ones((10, 3))
    assert calibration_terms(raw, noisy, 1).shape == (20, 3)  # one flight: both
    assert np.array_equal(calibration_terms(raw, noisy, 2), raw)  # flights carry it themselves


def _embedded(rng, trunk, kinds=("prop_a", "added_mass"), per_kind=30):
    """An ``Embedded`` of random rows the width of ``trunk``'s embedding: two flights of 40
    windows, and ``per_kind`` stand-ins of each kind, each moved along a direction of its own."""
    from diag.enrolment.enrol import Embedded, Windows
    from diag.enrolment.stand_ins import StandIns

    dim = 2 * trunk.model.kwargs["channels"][-1]
    flight = np.repeat([0, 1], 40)
    windows = Windows([None] * 80, flight, flight, flight)
    kind = [k for k in kinds for _ in range(per_kind)]
    faulty = rng.normal(size=(len(kind), dim))
    for j, k in enumerate(kinds):
        faulty[np.asarray(kind) == k, j] += 3.0
    stand_ins = StandIns(fold=np.tile([0, 1], len(kind) // 2), kind=kind,
                         signature_db=list(rng.uniform(0.0, 12.0, len(kind))))
    return Embedded([], windows, stand_ins, rng.normal(size=(80, dim)), rng.normal(size=80),
                    rng.normal(size=(80, dim)), rng.normal(size=80), faulty,
                    rng.normal(size=len(kind)), faulty + 0.1 * rng.normal(size=faulty.shape), None)


def _moved(embedded, which):
    """``embedded`` with the stand-ins ``which`` selects, and their noise copies, moved far."""
    from dataclasses import replace

    shift = 5.0 * np.asarray(which)[:, None]
    return replace(embedded, faulty=embedded.faulty + shift,
                   faulty_noisy=embedded.faulty_noisy + shift)


def test_a_kind_left_out_never_shapes_the_detector():
    """diag run enrol's kinds left out: the detector fitted without a kind is the same whatever
    that kind's stand-ins hold, and differs from the one that saw them."""
    from diag.core.model_file import load_model
    from diag.core.shipped_model import shipped_model_path
    from diag.enrolment.enrol import EnrolConfig, fit_enrolment

    trunk, config = load_model(shipped_model_path()), EnrolConfig()
    embedded = _embedded(np.random.default_rng(3), trunk)
    mass = np.asarray(embedded.stand_ins.kind) == "added_mass"
    moved = _moved(embedded, mass)
    left, again = (fit_enrolment(e, trunk, config, leave_out="added_mass")
                   for e in (embedded, moved))
    assert np.array_equal(left.detector.direction, again.detector.direction)
    assert left.threshold == again.threshold
    assert np.array_equal(left.held_out, again.held_out)
    seen = fit_enrolment(moved, trunk, config)
    assert not np.allclose(seen.detector.direction, left.detector.direction)
    # the kind left out is still scored, by the fit that never saw it
    assert len(left.stand_in_scores) == len(embedded.stand_ins.kind)


def test_stand_ins_the_drones_own_sound_hides_never_teach_the_head():
    """A stand-in under the drone's own shaft orders (signature under 0 dB) sounds like its
    healthy window: moving such stand-ins' embeddings leaves the detector as it was."""
    from dataclasses import replace

    from diag.core.model_file import load_model
    from diag.core.shipped_model import shipped_model_path
    from diag.enrolment.enrol import EnrolConfig, fit_enrolment

    trunk, config = load_model(shipped_model_path()), EnrolConfig()
    embedded = _embedded(np.random.default_rng(4), trunk)
    signature = np.tile([-9.0, 4.0], len(embedded.stand_ins.kind) // 2)
    stand_ins = replace(embedded.stand_ins, signature_db=list(signature))
    embedded = replace(embedded, stand_ins=stand_ins)
    moved = _moved(embedded, signature < 0)
    fits = [fit_enrolment(e, trunk, config) for e in (embedded, moved)]
    assert np.array_equal(fits[0].detector.direction, fits[1].detector.direction)
    assert fits[0].threshold == fits[1].threshold


def test_the_head_is_taught_by_the_audible_stand_ins_and_never_fewer_than_the_loudest():
    from diag.enrolment.stand_ins import TAUGHT_AT_LEAST, taught

    everyone = np.ones(40, bool)
    signature = np.r_[np.full(20, -12.0), np.linspace(0.0, 9.0, 20)]
    assert np.array_equal(taught(signature, everyone), signature >= 0)
    few = np.r_[np.linspace(-20.0, -1.0, 36), [1.0, 2.0, 3.0, 4.0]]
    kept = taught(few, everyone)
    assert kept.sum() == TAUGHT_AT_LEAST and kept[-TAUGHT_AT_LEAST:].all()
    among = np.arange(40) % 2 == 0  # a kind left out is never taught, even among the loudest
    assert not taught(few, among)[~among].any() and taught(few, among).sum() == TAUGHT_AT_LEAST
