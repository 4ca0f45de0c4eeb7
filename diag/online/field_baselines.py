"""Detectors from the field on the shaft-order imbalance metric (diag/online/imbalance.py),
replayed on the same flights as ours and calibrated the same way.

- ``px4``: an analogue of PX4's imbalanced-propeller check: the metric low-passed with a
  5 s time constant (first order, one step per hop), alarm when it reaches the threshold.
- ``cusum``: Page's CUSUM on the metric standardised against the flight's own first
  ``REFERENCE_S`` seconds (the level a healthy rotor of this airframe has today, learned at
  take-off, as a field detector would; a flight whose break comes sooner than that is judged
  against a broken reference and is likely missed) and the healthy calibration hops' spread
  within a flight: ``S_t = max(0, S_{t-1} + z_t - k)``, alarm when ``S_t >= threshold``,
  k = 0.5 (tuned to a shift of one standard deviation).
- ``page_hinkley``: the Page-Hinkley test for an increase of the standardised metric:
  ``m_t = sum_i (z_i - mean(z_1..z_i) - delta)``, alarm when ``m_t - min_j m_j >= threshold``
  (river's ``PageHinkley`` with alpha 1 and mode "up"). Written in numpy rather than taken
  from river: the sweep replays every threshold over every flight, which needs the whole
  statistic of a flight as arrays, not one Python call per hop; the test is five lines.

Each rule's statistic is a pure function of the per-hop metric, so the threshold sweep is
offline like ours; NaN hops (window not yet full) are not judged.
"""

from __future__ import annotations

import numpy as np

LOWPASS_TAU_S = 5.0
REFERENCE_S = 3.0
CUSUM_K = 0.5
PH_DELTA = 0.5


def standardiser(calibration: list) -> tuple[float, float]:
    """Mean and within-flight standard deviation of the metric over the healthy calibration
    hops (before any break), which set the scale of the CUSUM and Page-Hinkley statistics."""
    values, means = [], []
    for f in calibration:
        x = f["imbalance_db"]
        if f["onset_s"] is not None:
            x = x[: int(f["onset_s"] * f["sample_rate"] // f["hop_samples"])]
        x = x[np.isfinite(x)]
        if len(x):
            means.append(x.mean())
            values.append(x - x.mean())
    pooled = np.concatenate(values) if values else np.zeros(0)
    if len(pooled) < 2:
        return 0.0, 1.0
    return float(np.mean(means)), float(max(pooled.std(), 1e-6))


def px4_statistic(x: np.ndarray, hop_s: float) -> np.ndarray:
    alpha = hop_s / (LOWPASS_TAU_S + hop_s)
    y, out = x[0], np.empty_like(x)
    for i, v in enumerate(x):  # a first-order low-pass from the first judged hop
        y += alpha * (v - y)
        out[i] = y
    return out


def cusum_statistic(z: np.ndarray) -> np.ndarray:
    c = np.cumsum(z - CUSUM_K)
    return c - np.minimum(np.minimum.accumulate(c), 0.0)


def page_hinkley_statistic(z: np.ndarray) -> np.ndarray:
    running_mean = np.cumsum(z) / np.arange(1, len(z) + 1)
    m = np.cumsum(z - running_mean - PH_DELTA)
    return m - np.minimum(np.minimum.accumulate(m), 0.0)


RULES = {"px4_imbalance": "raw", "cusum_orders": "z", "page_hinkley_orders": "z"}


def statistics(name: str, flight: dict, scale: tuple[float, float]) -> tuple:
    """(judged hop indices, the rule's statistic after each of them) for one flight."""
    x = flight["imbalance_db"]
    judged = np.flatnonzero(np.isfinite(x))
    if not len(judged):
        return judged, np.zeros(0)
    values = x[judged]
    if name == "px4_imbalance":
        return judged, px4_statistic(values, flight["hop_samples"] / flight["sample_rate"])
    if name == "page_hinkley_orders":  # its running mean is its own reference
        return judged, page_hinkley_statistic(values / scale[1])
    hop_s = flight["hop_samples"] / flight["sample_rate"]
    reference = values[: max(1, int(round(REFERENCE_S / hop_s)))].mean()
    return judged, cusum_statistic((values - reference) / scale[1])


def alarm_times(flights: list, stats: list, threshold: float) -> list:
    """When each flight's statistic first reaches ``threshold`` (end of that hop), or None."""
    alarms = []
    for f, (judged, s) in zip(flights, stats):
        hit = np.flatnonzero(s >= threshold)
        alarms.append(None if not len(hit) else
                      (judged[hit[0]] + 1) * f["hop_samples"] / f["sample_rate"])
    return alarms


def threshold_grid(stats: list, n: int = 60) -> np.ndarray:
    """Thresholds spanning the statistic's calibration values (quantiles up to its maximum)."""
    values = np.concatenate([s for _, s in stats if len(s)] or [np.zeros(1)])
    grid = np.quantile(values, np.linspace(0.5, 1.0, n - 1))
    # and one above every value: the threshold that never fires on the calibration flights
    return np.unique(np.append(grid, values.max() + max(1e-6, 1e-3 * abs(values.max()))))
