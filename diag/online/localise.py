"""Which rotor broke, and how badly, from the ESCs' per-rotor shaft speeds.

Betaflight's bidirectional DShot and PX4's ``esc_status`` report every motor's rpm. When a
blade breaks, the flight controller holds attitude, so the damaged rotor spins faster than the
others for the same command (docs/ARCHITECTURE.md, "A broken blade"): +6% for a 9.6 in blade of
a 10 in propeller, about +21% for 8.6 in. So at the alarm, the broken rotor is the one whose
speed relative to the others' median rose most against a stretch a few seconds earlier, and
the size of that rise says how much blade is gone.

An rpm log here is an array (hops, rotors) of shaft rpm, one row per detector hop: the
environment's flights give it from the very trajectory propsim renders
(``rpm_per_hop``); ``diag watch --rpm-log`` reads one from a CSV.
"""

from __future__ import annotations

import numpy as np

from propsim.physics.synth import render_grid, shaft_speeds

RECENT_HOPS = 3  # the speeds at the alarm: its last 0.3 s
BEFORE_HOPS = (40, 15)  # the reference: from 4 s to 1.5 s before the alarm


def rpm_per_hop(recipe: dict, hop: int) -> np.ndarray:
    """Each rotor's mean shaft rpm over each whole hop of the flight, (hops, rotors)."""
    grid = render_grid(recipe)
    speeds = shaft_speeds(recipe, grid)[:, -grid.first:] * 60.0  # from t = 0 on
    n = speeds.shape[1] // hop
    return speeds[:, : n * hop].reshape(len(speeds), n, hop).mean(axis=2).T.astype(np.float32)


def relative_speed(rpm: np.ndarray) -> np.ndarray:
    """Each rotor's rpm over the median of all rotors, per hop."""
    return rpm / np.median(rpm, axis=1, keepdims=True)


def speed_rise(rpm: np.ndarray, alarm_hop: int) -> np.ndarray:
    """Per rotor, the log of its relative speed at the alarm over that a few seconds before."""
    rel = np.log(relative_speed(np.asarray(rpm, np.float64)[: alarm_hop + 1]))
    now = rel[max(0, alarm_hop + 1 - RECENT_HOPS):].mean(axis=0)
    lo, hi = max(0, alarm_hop - BEFORE_HOPS[0]), max(1, alarm_hop - BEFORE_HOPS[1])
    return now - rel[lo:hi].mean(axis=0)


def broken_rotor(rpm: np.ndarray, alarm_hop: int) -> int:
    """Index of the rotor whose speed rose most against the others before the alarm."""
    return int(np.argmax(speed_rise(rpm, alarm_hop)))


def severity_boundary(rises: dict) -> float | None:
    """The speed rise that separates the kinds of damage seen on calibration flights: the
    midpoint between the two kinds' median rises (two kinds: the paper's prop_a and prop_b)."""
    medians = sorted((float(np.median(v)), k) for k, v in rises.items() if len(v))
    if len(medians) != 2:
        return None
    return (medians[0][0] + medians[1][0]) / 2


def severity_kind(rise: float, boundary: float, kinds: tuple) -> str:
    """``kinds``: (milder, worse) names; a rise above the boundary is the worse damage."""
    return kinds[1] if rise > boundary else kinds[0]
