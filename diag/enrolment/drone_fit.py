"""What enrolment fits of one drone, and the honest held-out scores of its windows.

Two things are fitted on the embeddings of the drone's windows (its own healthy windows and
their noise copies, and faulty stand-ins made of them with theirs):

- the Gaussian of its healthy sound (gaussian.py), whose distance hears any change;
- the stand-in head: a logistic regression on the embedding in units of the drone's enrolled
  spread, healthy against stand-ins (every damage kind propsim makes), balanced. Only the
  stand-ins the drone's own sound does not hide teach it (``stand_ins.taught``): a buried
  one sounds like its healthy window and would teach that window's noise. It learns
  which way damage moves this drone's own embedding, where the trunk's own fault log-odds
  learnt it on propsim's fleet. Measured by ``diag run enrol`` (docs/enrolment.md), adding
  it ranks the synthetic drones' faults higher, and so does it on a kind whose stand-ins
  it never saw (``fit_enrolment``'s ``leave_out``). The L2 penalty
  (``HEAD_C``) keeps a minute's hundred-odd stand-ins from fitting a direction per noise
  draw in 256 dimensions; the figures barely move between C = 0.01 and 1.

The three scores are summed (``term_weights``: without the distance when one flight was
enrolled). A window's held-out scores (``held_out_terms``) come from a Gaussian and a head
fitted without its fold (``gaussian.fold_of_windows``), and so do those of the stand-ins and
noise copies made from it: the threshold then hears what a later flight brings, not the fit
(``calibration_terms``: with one flight, the noise copies' scores too).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from sklearn.linear_model import LogisticRegression

from diag.enrolment.gaussian import Gaussian, distances, fit_gaussian, one_flight

HEAD_C = 0.1  # inverse L2 strength of the stand-in head, on standardised dimensions


def term_weights(n_flights: int) -> np.ndarray:
    """The weight of each of ``models.TERMS`` in the score: all three, but no distance when
    one flight was enrolled (``gaussian.one_flight``). Fitted on one flight, the distance's
    held-out spread is that flight's, and a later flight's thrust, place and wind move it
    many such spreads: on 20 synthetic drones enrolled on one 10 s flight and judged on
    flights elsewhere (3 seeds), the sum with the distance called 35% of their healthy clips
    faulty and without it 12%, and ranked faults lower with it (ROC-AUC 0.629 against 0.645;
    docs/enrolment.md, "One recording"). From two flights on, each is judged by a fit on the
    others, so the distance's spread includes what flights differ by, and it stays."""
    return np.array([0.0 if one_flight(n_flights) else 1.0, 1.0, 1.0])


def calibration_terms(held_raw: np.ndarray, held_noisy: np.ndarray, n_flights: int) -> np.ndarray:
    """The held-out rows the scores are standardised on and the threshold is set on: the
    healthy windows', and with one flight their noise copies' too. From two flights on, what
    differs between flights is in the held-out windows themselves; one flight carries none of
    it, and the noise copies are what it has of another day's sound. Measured by diag run
    enrol on 10 synthetic drones enrolled on one 10 s flight (3 seeds; docs/enrolment.md, "One
    recording"): 14.7% of their healthy flights elsewhere called faulty on the windows alone,
    8.3% with the copies, at the same ROC-AUC; audible faults caught 49.5% and 40.8%."""
    return np.concatenate([held_raw, held_noisy]) if one_flight(n_flights) else held_raw


class DroneFit(NamedTuple):
    gaussian: Gaussian
    direction: np.ndarray  # (dim,): the stand-in head's weights on the standardised embedding
    offset: float


def fit_drone(healthy: np.ndarray, faulty: np.ndarray, seed: int = 0) -> DroneFit:
    """The Gaussian of ``healthy`` (rows) and the head telling them from ``faulty``; with no
    stand-ins the head is zero and adds nothing."""
    gaussian = fit_gaussian(healthy)
    if not len(faulty):
        return DroneFit(gaussian, np.zeros(healthy.shape[1]), 0.0)
    x = np.concatenate([standardised(gaussian, healthy), standardised(gaussian, faulty)])
    y = np.r_[np.zeros(len(healthy)), np.ones(len(faulty))]
    head = LogisticRegression(C=HEAD_C, max_iter=3000, class_weight="balanced",
                              random_state=seed).fit(x, y)
    return DroneFit(gaussian, head.coef_[0].astype(np.float64), float(head.intercept_[0]))


def standardised(gaussian: Gaussian, embeddings: np.ndarray) -> np.ndarray:
    return (np.asarray(embeddings, dtype=np.float64) - gaussian.centre) / gaussian.scale


def raw_terms(fit: DroneFit, embeddings: np.ndarray, fault_logits: np.ndarray) -> np.ndarray:
    """The enrolled detector's raw scores (``diag.core.models.TERMS``, one column each) of
    embedded windows: distance, the trunk's fault log-odds, the stand-in head's log-odds."""
    head = standardised(fit.gaussian, embeddings) @ fit.direction + fit.offset
    return np.stack([distances(fit.gaussian, embeddings), np.asarray(fault_logits, float),
                     head], axis=1)


def held_out_terms(healthy: np.ndarray, healthy_folds: np.ndarray, faulty: np.ndarray,
                   faulty_folds: np.ndarray, scored: list, seed: int = 0) -> list[np.ndarray]:
    """``raw_terms`` of the rows of each scored set (embeddings, fault log-odds, folds) under
    a fit on the healthy and faulty rows of the other folds: one fit per fold serves them all."""
    out = [np.full((len(rows), 3), np.nan) for rows, _, _ in scored]
    for fold in np.unique(np.concatenate([folds for _, _, folds in scored])):
        fit = fit_drone(healthy[healthy_folds != fold], faulty[faulty_folds != fold], seed)
        for terms, (rows, logits, folds) in zip(out, scored):
            judged = folds == fold
            if judged.any():
                terms[judged] = raw_terms(fit, rows[judged], logits[judged])
    return out
