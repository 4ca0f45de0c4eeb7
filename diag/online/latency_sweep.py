"""When the online rule would sound the alarm on recorded flights (their per-hop P(faulty)):
at one threshold (``alarm_times``) or at every threshold of a sweep at once
(``sweep_alarm_times``), as the end of the hop it fires on, timed as the env times it."""

from __future__ import annotations

import numpy as np

from diag.online.rules import first_alarms, replay


def alarm_times(flights: list, rule) -> list:
    """Per flight, when the online rule would sound the alarm (end of that hop), or None."""
    return [_hop_end_s(f, replay(rule, f["p"])) for f in flights]


def _hop_end_s(flight: dict, hop: int | None) -> float | None:
    """When ``hop`` of ``flight`` ends, as the env computes t_s, so times compare exactly."""
    return None if hop is None else (hop + 1) * flight["hop_samples"] / flight["sample_rate"]


def sweep_alarm_times(flights: list, rule, thresholds) -> list[list]:
    """``alarm_times(flights, rule.with_threshold(t))`` for each t of ``thresholds``, with each
    flight's statistic computed once for all of them (``rules.first_alarms``): the sweep and
    the drift choice replay every threshold over thousands of flights."""
    hops = np.array([first_alarms(rule, f["p"], thresholds) for f in flights],
                    dtype=np.int64).reshape(len(flights), len(thresholds))
    return [[_hop_end_s(f, None if h < 0 else int(h)) for f, h in zip(flights, column)]
            for column in hops.T]
