"""Calibration of ``diag latency``'s detector on the calibration flights: the operating
threshold (``choose_threshold``: the most sensitive one whose false alarms stay within the
target, by one of ``CRITERIA``) and, for CUSUM with no drift given, the drift
(``choose_drift`` over ``DRIFTS``: each drift at its own threshold, ranked by one of
``DRIFT_CHOICES``)."""

from __future__ import annotations

from dataclasses import replace
from functools import partial

from diag.online.latency_metrics import TARGETS, outcome_metrics, upper_95
from diag.online.latency_sweep import alarm_times, sweep_alarm_times

# CUSUM drifts tried when none is given: the drift and the threshold are chosen together on the
# calibration flights. A detector whose healthy log-odds sit near 0 needs a positive drift (or
# healthy hops would add up); one whose breaks hover near 0 gains from a negative one.
DRIFTS = (-2.0, -1.0, 0.0, 1.0, 2.0, 3.0, 4.0, 5.0)
# What the calibration holds within the false-alarm target, per threshold: "rate", the false
# alarms per hour seen on the calibration flights; "upper_95", their exact Poisson 95% upper
# bound, so the calibration shows the target is met and a short one cannot pass (a threshold
# just above the worst healthy excursion of H calibration hours alarms about once per H hours
# on new flights, whatever the target: the rate criterion cannot pin a rate below 1 / H).
CRITERIA = {"rate": "calibration_false_alarms_per_hour",
            "upper_95": "calibration_false_alarms_upper_95"}
# The default: the calibration must show the target at 95% confidence, not hope for it;
# ``hours_to_show`` sizes the calibration flights so that it can.
DEFAULT_CRITERION = "upper_95"
# How choose_drift ranks the drifts that meet the false-alarm target: "misses", fewest
# calibration misses first; "targets", the one with the most room under the delay or miss
# target it comes closest to, or the least over it where none is within them all (a drift that
# misses none may buy it with a slow median, as a low drift needs a high threshold).
DRIFT_CHOICES = ("misses", "targets")
# "targets" by default: "misses" picks a drift that misses no calibration break by a threshold
# so high that its median delay is past the target (drift 0, threshold 27, median 0.58 s on the
# README's model, where "targets" found drift 2 at 0.42 s with as few misses).
DEFAULT_DRIFT_BY = "targets"
DELAY_AND_MISS = ("median_delay_s", "p95_delay_s", "missed_rate")


def choose_drift(calibration: list, rule, drifts, grid, target: float,
                 criterion: str = DEFAULT_CRITERION, drift_by: str = DEFAULT_DRIFT_BY):
    """The CUSUM drift (and rule) that, at its own threshold chosen by ``choose_threshold`` on the
    calibration flights, ranks first there by ``drift_by`` (``_drift_rank``); only drifts that
    meet the false-alarm target compete while any does. Returns the rule (its
    threshold is set later, as for a fixed drift) and one row per drift for the result."""
    rows = []
    for drift in drifts:
        candidate = replace(rule, drift=float(drift))
        sweep = [{"threshold": float(t), **calibration_keys(outcome_metrics(calibration, a))}
                 for t, a in zip(grid, sweep_alarm_times(calibration, candidate, grid))]
        threshold, reached = choose_threshold(sweep, target, criterion)
        m = outcome_metrics(calibration,
                            alarm_times(calibration, candidate.with_threshold(threshold)))
        rows.append({"drift": float(drift), "threshold": threshold, "target_reached": reached,
                     **{f"calibration_{k}": m[k]
                        for k in ("median_delay_s", "p95_delay_s",
                                  "missed_rate", "false_alarms_per_hour")}})
    best = min(rows, key=partial(_drift_rank, drift_by=drift_by))
    return replace(rule, drift=best["drift"]), rows


def target_share(row: dict) -> float:
    """The largest share of its target that a drift row's calibration delay or misses use (1:
    at a target; over 1: past one; inf: not measured)."""
    values = [row[f"calibration_{k}"] for k in DELAY_AND_MISS]
    if any(v is None for v in values):
        return float("inf")
    return max(v / TARGETS[k] for k, v in zip(DELAY_AND_MISS, values))


def _drift_rank(row: dict, drift_by: str) -> tuple:
    """Lower is better: meets the false-alarm target; then by ``targets`` the least share of its
    closest delay or miss target used (``target_share``: the most room under every target, or
    the least over the worst; new flights move each figure a little, and a drift whose
    calibration median sat at 0.492 s gave 0.504 s on the reported flights), by ``misses`` the
    fewest misses; then the lowest p95 and median delay; then the drift nearest 0 (a tie:
    calibration flights with no break at all)."""
    inf = float("inf")
    p95, median = (inf if row[f"calibration_{k}"] is None else row[f"calibration_{k}"]
                   for k in ("p95_delay_s", "median_delay_s"))
    first = (target_share(row) if drift_by == "targets"
             else row["calibration_missed_rate"] or 0.0)
    return (not row["target_reached"], first, p95, median, abs(row["drift"]))


def choose_threshold(sweep: list, target: float,
                     criterion: str = DEFAULT_CRITERION) -> tuple[float, bool]:
    """The most sensitive threshold (lowest: higher thresholds only alarm later) whose
    calibration false alarms (per hour, or their upper bound: ``CRITERIA``) are at most
    ``target``; else the least sensitive."""
    key = CRITERIA[criterion]
    ok = [row["threshold"] for row in sweep
          if row[key] is not None and row[key] <= target]
    if ok:
        return min(ok), True
    return max(row["threshold"] for row in sweep), False


def hours_to_show(target: float, criterion: str) -> float:
    """Healthy calibration hours below which no threshold can meet ``criterion`` at ``target``
    false alarms per hour: for "upper_95", the hours whose bound with no false alarm at all is the
    target (about 3 / target: 6 h for 0.5 per hour); "rate" asks for none."""
    return upper_95(0, 1.0) / target if criterion == "upper_95" else 0.0


def calibration_keys(metrics: dict) -> dict:
    """A sweep row's calibration false alarms, one key per criterion (``CRITERIA``)."""
    return {"calibration_false_alarms_per_hour": metrics["false_alarms_per_hour"],
            "calibration_false_alarms_upper_95": metrics["false_alarms_upper_95"]}
