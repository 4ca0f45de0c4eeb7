"""The drone's healthy sound as a Gaussian over window embeddings, and honest held-out scores.

Each embedding dimension is standardised by the enrolled windows' own spread, then a
Ledoit-Wolf shrunk covariance gives the precision matrix: with a minute of audio there are
fewer windows than dimensions, and shrinkage keeps the inverse finite and stable. The distance
of a window is its Mahalanobis distance to the enrolled mean (DCASE's and ICSV's healthy-only
setting: no faulty sound is needed).

A threshold set on the windows the Gaussian was fitted on would be far too low (each window
pulls the fit towards itself), so every window is scored by a Gaussian fitted without its own
fold (``drone_fit.held_out_terms``): runs of whole flights (recordings, or the parts of one
between silences) when there are at least ``MIN_FLIGHT_FOLDS``, else contiguous stretches
of time. What varies between flights (distance, room, thrust) is then inside the threshold,
as it will be on a later flight.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from sklearn.covariance import LedoitWolf

FOLDS = 5
MIN_FLIGHT_FOLDS = 2  # fewer flights than this: folds are stretches of time instead
SCALE_FLOOR = 1e-2  # of the mean spread: a dimension that never moves is not divided by ~0


class Gaussian(NamedTuple):
    centre: np.ndarray  # (dim,)
    scale: np.ndarray  # (dim,)
    precision: np.ndarray  # (dim, dim), of the standardised embeddings


def fit_gaussian(embeddings: np.ndarray) -> Gaussian:
    x = np.asarray(embeddings, dtype=np.float64)
    centre = x.mean(axis=0)
    spread = x.std(axis=0)
    scale = spread + SCALE_FLOOR * max(float(spread.mean()), 1e-12)
    shrunk = LedoitWolf().fit((x - centre) / scale)
    return Gaussian(centre, scale, shrunk.precision_)


def distances(gaussian: Gaussian, embeddings: np.ndarray) -> np.ndarray:
    """Mahalanobis distance of each embedding (rows) to the Gaussian."""
    z = (np.asarray(embeddings, dtype=np.float64) - gaussian.centre) / gaussian.scale
    return np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", z, gaussian.precision, z), 0.0))


def one_flight(n_flights: int) -> bool:
    """Whether the folds are stretches of one flight: its held-out scores then hear how one
    flight varies, not how flights differ."""
    return n_flights < MIN_FLIGHT_FOLDS


def one_flight_caution(n_flights: int) -> str | None:
    """One line when the folds are stretches of one flight."""
    if not one_flight(n_flights):
        return None
    return ("one flight enrolled (one recording, no silence in it): the threshold knows how "
            "this flight varies, not how one flight differs from the next (thrust, place, "
            "wind), so the distance to its sound is left out of the score and a later flight "
            "may still raise more false alarms than asked. Enrol on two or more flights, of "
            "other days and places where you can")


def fold_of_windows(flight: np.ndarray, position: np.ndarray) -> np.ndarray:
    """The fold of each window: its flight's, when there are enough flights, else the stretch
    of its recording it falls in (``position``: 0 at the start, 1 at the end)."""
    # Flights that gave windows, numbered afresh: one with none must not count as a fold.
    _, flight = np.unique(np.asarray(flight), return_inverse=True)
    n_flights = int(flight.max()) + 1 if len(flight) else 0
    if not one_flight(n_flights):
        # Runs of neighbouring flights (in name order, usually the order they were made),
        # not every fifth one: clips cut from one flight sit together in one fold, so the
        # threshold hears what differs between flights, as a later flight will.
        return np.minimum(flight * FOLDS // n_flights, FOLDS - 1)
    return np.minimum((np.asarray(position) * FOLDS).astype(int), FOLDS - 1)
