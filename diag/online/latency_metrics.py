"""How one alarm time per flight scores for ``diag latency``: delays, misses, false alarms per
hour of healthy flight (with their Poisson 95% upper bound), per kind of damage, against
``TARGETS``.

Accounting follows the environment: an alarm at the end of hop i (``t = i * hop_s``) is true
when the blade broke before it, else false; no alarm is a miss on a faulty flight. Healthy
flight time is what a false alarm can interrupt: whole healthy flights, and faulty flights up
to the break (each up to its alarm, if that came first).
"""

from __future__ import annotations

import numpy as np
from scipy.stats import chi2

# The streaming detector's goals (issue 24): the false-alarm rate measured, and its 95% upper
# bound, which only enough healthy hours can bring under the limit.
TARGETS = {"median_delay_s": 0.5, "p95_delay_s": 1.5, "missed_rate": 0.01,
           "false_alarms_per_hour": 0.5, "false_alarms_per_hour_upper95": 1.0}


def outcome_metrics(flights: list, alarms: list) -> dict:
    """Delays, misses and false alarms of one alarm time (or None) per flight."""
    delays, missed, false_alarms, healthy_s = [], 0, 0, 0.0
    faulty = sum(f["onset_s"] is not None for f in flights)
    for f, alarm in zip(flights, alarms):
        onset, end = f["onset_s"], len(f["p"]) * f["hop_samples"] / f["sample_rate"]
        heard = end if alarm is None else alarm
        healthy_s += heard if onset is None else min(onset, heard)
        if alarm is not None and onset is not None and alarm > onset:
            delays.append(alarm - onset)
        elif alarm is not None:
            false_alarms += 1
        elif onset is not None:
            missed += 1
    hours = healthy_s / 3600.0
    return {"true_alarms": len(delays), "faulty_flights": faulty,
            "healthy_flights": len(flights) - faulty,
            "median_delay_s": _stat(np.median, delays),
            "p95_delay_s": _stat(lambda d: np.percentile(d, 95), delays),
            "max_delay_s": _stat(np.max, delays), "missed": missed,
            "missed_rate": missed / faulty if faulty else None, "false_alarms": false_alarms,
            "healthy_hours": round(hours, 6),
            "false_alarms_per_hour": false_alarms / hours if hours else None,
            # Poisson 95% upper bound: with 0 false alarms, about 3 / healthy_hours.
            "false_alarms_per_hour_upper95": upper_95(false_alarms, hours),
            "false_alarms_upper_95": upper_95(false_alarms, hours),
            # mean healthy flight time between false alarms; none seen: at least 1 / upper bound
            "arl0_hours": hours / false_alarms if false_alarms else None,
            "arl0_hours_lower_95": (1.0 / upper_95(false_alarms, hours)) if hours else None}


def upper_95(events: int, hours: float) -> float | None:
    """Exact (Garwood) one-sided 95% upper bound of a Poisson rate per hour: with 0 events,
    about 3 / hours."""
    return float(chi2.ppf(0.95, 2 * (events + 1)) / 2 / hours) if hours else None


def by_condition(flights: list, alarms: list) -> dict:
    """Delay, p95 and missed per kind of damage (and severity, where flights differ in it)."""
    groups: dict = {}
    for f, a in zip(flights, alarms):
        if f["onset_s"] is not None:
            groups.setdefault(f.get("condition", "faulty"), []).append((f, a))
    out = {}
    for name, pairs in sorted(groups.items()):
        m = outcome_metrics([f for f, _ in pairs], [a for _, a in pairs])
        severities = sorted({f.get("severity") for f, _ in pairs} - {None})
        out[name] = {k: m[k] for k in ("faulty_flights", "true_alarms", "median_delay_s",
                                       "p95_delay_s", "max_delay_s", "missed", "missed_rate")}
        out[name]["severity"] = severities[0] if len(severities) == 1 else severities
    return out


def meets_targets(metrics: dict) -> dict:
    """Target name -> True (met), False (missed) or None (no data), for the report."""
    return {k: None if metrics.get(k) is None else metrics[k] <= limit
            for k, limit in TARGETS.items()}


def _stat(fn, values) -> float | None:
    return float(fn(values)) if len(values) else None
