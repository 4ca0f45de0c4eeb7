"""`diag latency`: how soon after a propeller breaks the streaming detector raises the alarm,
and how often it cries wolf, over seeded flights of ``diag/PropFault-v0``.

Each flight is rendered once (as ``env.reset`` renders it) and the model's P(faulty) after every
hop is computed once (``replay.flight_probabilities``: one STFT of the flight, the windows the
online detector judges, in batches; flights spread over worker processes); every threshold
of the sweep is then replayed offline from those numbers with the rule's ``first_alarm``, which
is exactly where the online rule would fire. The operating threshold is the most sensitive one
whose false alarms stay within the target on *calibration* flights (other seeds): by default
their Poisson 95% upper bound, on calibration flights that hold enough healthy hours to show
it. The figures reported come from the reported flights, which played no part in choosing it.
With CUSUM and no drift given, the drift is chosen on the calibration flights too
(``choose_drift`` over ``DRIFTS``: each drift at its own threshold; by default, of those within
the delay and miss targets, the one with the most room under them).

Beside it, the paper-style baseline: the same model judging back-to-back 6 s clips of the same
flights, the alarm at the end of the first clip it calls faulty.

The parts: ``latency_sweep`` (alarm times from the per-hop numbers), ``latency_calibration``
(threshold and drift), ``latency_metrics`` (delays, misses, false alarms; the accounting),
``latency_baselines``, ``latency_localisation`` (rotor and damage kind at each alarm) and
``latency_plots``; here, the entry point, the flights and the top-up to the healthy hours asked.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from functools import partial
from pathlib import Path

import numpy as np
from tqdm import tqdm

from diag.core.model_file import as_loaded
from diag.online.detect import StreamingDetector
from diag.online.env import PropFaultEnv
from diag.online.flight import FlightSettings
from diag.online.imbalance import imbalance_per_hop
from diag.online.latency_baselines import baseline_alarm, baseline_score, field_baseline_scores
from diag.online.latency_calibration import (
    CRITERIA,
    DEFAULT_CRITERION,
    DEFAULT_DRIFT_BY,
    DRIFT_CHOICES,
    DRIFTS,
    calibration_keys,
    choose_drift,
    choose_threshold,
    hours_to_show,
)
from diag.online.latency_localisation import rotor_and_severity
from diag.online.latency_metrics import TARGETS, by_condition, outcome_metrics
from diag.online.latency_plots import plot_delay_by_severity, plot_operating_curve
from diag.online.latency_sweep import alarm_times, sweep_alarm_times
from diag.online.localise import rpm_per_hop
from diag.online.replay import Replayer, ReplayJob, replay_flights, worker_judge
from diag.online.rules import default_thresholds, make_rule
from propsim.io.console import progress_disabled
from propsim.io.errors import UserError

CALIBRATION_OFFSET = 10_000  # calibration flights use seeds seed + 10_000 + i
# A target that needs more healthy calibration hours than this (upper_95 under 0.003 false
# alarms per hour) is refused: half a million flights of 30 s, days of CPU.
MAX_CALIBRATION_HOURS = 1000.0


def measure_latency(model_file, airframe_paths: Sequence, episodes: int | None, seed: int = 0,
                    flight_s: float = 30.0, rule: str = "cusum", rule_settings: dict | None = None,
                    thresholds=None,
                    target_false_alarms_per_hour: float = TARGETS["false_alarms_per_hour"],
                    calibration_episodes: int | None = None, fault_probability: float = 0.5,
                    hop_s: float = 0.1, window_s: float | None = None, every_n_hops: int = 1,
                    baseline_clip_s: float = 6.0, plots: str | Path | None = None,
                    progress: bool | None = None, workers: int = 1,
                    cache_dir: str | Path | None = None, hours: float | None = None,
                    field_baselines: bool = False, criterion: str = DEFAULT_CRITERION,
                    drift_by: str = DEFAULT_DRIFT_BY) -> dict:
    """Run the flights, sweep the thresholds, pick one on calibration flights; a JSON-able dict.

    ``hours``: run enough reported flights for at least that many healthy flight-hours
    (``episodes``, if given, is then a floor). Calibration flights default to as many, and
    always hold at least the healthy hours ``criterion`` needs to show the target
    (``hours_to_show``: 6 h for 0.5 false alarms per hour under the default upper_95, topped up
    with further seeds); ``calibration_episodes`` too few on average is refused before any
    flight.
    ``field_baselines``: also score the PX4-like, CUSUM and Page-Hinkley detectors on the
    shaft-order metric (``diag latency`` does unless told not to; it costs about as much as
    the model per flight). ``workers``: replay processes; ``cache_dir``: a ``FlightCache``.
    ``criterion``: what of the calibration flights' false alarms must stay within the target
    (``CRITERIA``), for our threshold and drift and the field baselines' alike. ``drift_by``:
    how the CUSUM drift is ranked on the calibration flights (``DRIFT_CHOICES``)."""
    if criterion not in CRITERIA:
        raise UserError(f"criterion: one of {', '.join(CRITERIA)}, got {criterion!r}")
    if drift_by not in DRIFT_CHOICES:
        raise UserError(f"drift_by: one of {', '.join(DRIFT_CHOICES)}, got {drift_by!r}")
    if hours is not None:
        episodes = max(episodes or 0, episodes_for_hours(hours, flight_s, fault_probability))
    if episodes is None or int(episodes) != episodes or episodes < 1:
        raise UserError(f"episodes: a whole number >= 1, got {episodes}")
    target = target_false_alarms_per_hour
    if not (isinstance(target, (int, float)) and math.isfinite(target) and target > 0):
        raise UserError(f"--false-alarms-per-hour: a number > 0, got {target}")
    loaded = as_loaded(model_file)
    base_rule = make_rule(rule, **(rule_settings or {}))
    detector = StreamingDetector(loaded, window_s, base_rule, every_n_hops=every_n_hops,
                                 calibrated=False)
    env = PropFaultEnv(airframes=tuple(str(a) for a in airframe_paths), flight_s=flight_s,
                       hop_s=hop_s, fault_probability=fault_probability)
    grid = np.asarray(default_thresholds(base_rule) if thresholds is None else thresholds, float)
    need = hours_to_show(target, criterion)
    n_cal = calibration_flights(calibration_episodes, episodes, need, env.settings, target)

    bar = tqdm(total=episodes + n_cal, desc="latency", unit="flight",
               disable=progress_disabled(progress))
    # One set of workers for every pass: each worker starts (model, trace) once.
    with Replayer(replay_job(env, detector, cache_dir), workers) as replayer:
        fly = partial(run_flights, env, detector, bar=bar, field_baselines=field_baselines,
                      rpm_logs=True, replayer=replayer)
        top_up = partial(fly_for_hours, bar=bar, settings=env.settings)
        # topped up to the hours its criterion needs, an asked count too: chance may leave the
        # flights short of what they hold on average, and then nothing would pass
        calibration = top_up(fly, seed + CALIBRATION_OFFSET, n_cal, need or None)
        reported = top_up(partial(fly, baseline_clip_s=baseline_clip_s), seed, episodes, hours)
    bar.close()
    episodes, n_cal = len(reported), len(calibration)
    drift_rows = None
    if rule == "cusum" and "drift" not in (rule_settings or {}):
        base_rule, drift_rows = choose_drift(calibration, base_rule, DRIFTS, grid,
                                             target_false_alarms_per_hour, criterion, drift_by)

    sweep = [{"threshold": float(t), **calibration_keys(outcome_metrics(calibration, c)),
              **outcome_metrics(reported, r)}
             for t, c, r in zip(grid, sweep_alarm_times(calibration, base_rule, grid),
                                sweep_alarm_times(reported, base_rule, grid))]
    chosen, reached = choose_threshold(sweep, target_false_alarms_per_hour, criterion)
    chosen_rule = base_rule.with_threshold(chosen)
    alarms, cal_alarms = alarm_times(reported, chosen_rule), alarm_times(calibration, chosen_rule)
    cal = outcome_metrics(calibration, cal_alarms)
    result = {
        "episodes": episodes, "seed": seed, "flight_s": flight_s, "hop_s": env.hop_s,
        "airframes": [str(a) for a in airframe_paths], "model": loaded.path or loaded.name,
        "model_name": loaded.name, "window_s": detector.window_s, "every_n_hops": every_n_hops,
        **chosen_rule.describe(),
        **outcome_metrics(reported, alarms),
        "calibration": {
            "episodes": n_cal,
            "seeds": f"{seed + CALIBRATION_OFFSET}..{seed + CALIBRATION_OFFSET + n_cal - 1}",
            "target_false_alarms_per_hour": target_false_alarms_per_hour,
            "criterion": criterion, "target_reached": reached,
            "healthy_hours": cal["healthy_hours"],
            "false_alarms_per_hour": cal["false_alarms_per_hour"],
            "false_alarms_upper_95": cal["false_alarms_upper_95"],
            "note": (f"{'threshold' if drift_rows is None else 'CUSUM drift and threshold'} "
                     f"chosen on {n_cal} calibration flights (seeds from "
                     f"{seed + CALIBRATION_OFFSET}; {cal['healthy_hours']:.3g} healthy hours, "
                     f"{cal['false_alarms']} false alarm(s) there, at most "
                     f"{cal['false_alarms_upper_95']:.3g} per hour at 95% confidence), not on "
                     f"the {episodes} reported flights (seeds {seed}..{seed + episodes - 1})"
                     if reached else
                     f"no threshold of the sweep met the false-alarm target ({criterion}) on the "
                     "calibration flights; the least sensitive one is reported")},
        "hours_asked": hours,
        "by_condition": by_condition(reported, alarms),
        "baseline": baseline_score(reported, baseline_clip_s),
        **({} if drift_rows is None else {"drift_calibration": drift_rows}),
        "sweep": sweep,
        "flights": [{"seed": f["seed"], "onset_s": f["onset_s"], "alarm_s": a,
                     "condition": f["condition"], "severity": f["severity"],
                     "baseline_alarm_s": f["baseline_alarm_s"]}
                    for f, a in zip(reported, alarms)],
    }
    where = rotor_and_severity(calibration, cal_alarms, reported, alarms)
    calls = where.pop("calls")
    result.update(where)
    for row in result["flights"]:
        row.update(calls.get(row["seed"], {}))
    result["baselines"] = {f"paper_clips_{baseline_clip_s:g}s": result["baseline"]}
    if field_baselines:
        result["baselines"].update(field_baseline_scores(calibration, reported,
                                                         target_false_alarms_per_hour, criterion))
    if plots is not None:
        result["plot"] = str(plot_operating_curve(result, Path(plots) / "operating_curve.png"))
        result["severity_plot"] = str(plot_delay_by_severity(
            reported, alarms, Path(plots) / "delay_by_severity.png"))
    return result


def calibration_flights(asked, episodes: int, need_hours: float, settings: FlightSettings,
                        target: float) -> int:
    """How many calibration flights to start with (``fly_for_hours`` tops them up to
    ``need_hours``): ``asked``, else as many as the reported ones and at least enough for
    ``need_hours`` healthy hours on average. Refused in one line: an ``asked`` count whose
    flights hold too few healthy hours on average for the criterion to pass (its threshold would
    be the sweep's least sensitive, with nothing shown), and a target that needs more than
    ``MAX_CALIBRATION_HOURS``."""
    flight = (settings.flight_s, settings.fault_probability, settings.onset_window)
    if need_hours > MAX_CALIBRATION_HOURS:
        raise UserError(f"--false-alarms-per-hour {target:g}: showing it at 95% confidence needs "
                        f"{need_hours:.3g} healthy calibration hours, more than "
                        f"{MAX_CALIBRATION_HOURS:g}; give a target of at least "
                        f"{hours_to_show(1.0, 'upper_95') / MAX_CALIBRATION_HOURS:.2g} per hour, "
                        f"or --calibrate-by rate")
    per_flight_s = expected_healthy_s(*flight)
    if need_hours and per_flight_s <= 0:
        raise UserError("calibration: these flights hold no healthy time (fault probability 1 "
                        "and breaks at take-off), so no false-alarm rate can be shown")
    if asked is None:
        return max(episodes, episodes_for_hours(need_hours, *flight) if need_hours else 1)
    if isinstance(asked, bool) or not isinstance(asked, numbers.Integral) or asked < 1:
        raise UserError(f"--calibration-episodes: a whole number >= 1, got {asked}")
    held = asked * per_flight_s / 3600
    if held < need_hours:
        raise UserError(
            f"--calibration-episodes {asked}: {asked} flights of {settings.flight_s:g} s hold "
            f"about {held:.2f} healthy hours; showing at most {target:g} false alarms per hour "
            f"at 95% confidence (--calibrate-by upper_95, the default) needs {need_hours:.1f} h "
            f"(about {episodes_for_hours(need_hours, *flight)} flights): give more, leave it out "
            f"to fly as many, or --calibrate-by rate")
    return int(asked)


def fly_for_hours(fly, first_seed: int, count: int, hours: float | None, bar,
                  settings: FlightSettings) -> list[dict]:
    """``fly`` the seeds from ``first_seed``, ``count`` of them, then more until they hold at
    least ``hours`` healthy hours (None: no more), since chance may fall short of the count
    ``episodes_for_hours`` expects."""
    flights = fly(range(first_seed, first_seed + count))
    while hours is not None and healthy_hours_heard(flights) < hours:
        more = episodes_for_hours(hours - healthy_hours_heard(flights), settings.flight_s,
                                  settings.fault_probability, settings.onset_window)
        bar.total += more
        flights += fly(range(first_seed + len(flights), first_seed + len(flights) + more))
    return flights


def run_flights(env: PropFaultEnv, detector: StreamingDetector, seeds, baseline_clip_s=None,
                bar=None, workers: int = 1, cache_dir=None,
                field_baselines: bool = False, rpm_logs: bool = False,
                replayer: Replayer | None = None) -> list[dict]:
    """Replay each seeded flight of ``env``'s settings (``replay.replay_flights``); keep what
    scoring needs: onset, condition, per-hop P(faulty), and (with ``baseline_clip_s``) the
    paper-style alarm time. ``replayer``: one already started for this job (then ``workers``
    and ``cache_dir`` are its own)."""
    measures = () if baseline_clip_s is None else (partial(_baseline_measure, baseline_clip_s),)
    if field_baselines:
        measures += (_imbalance_measure,)
    if rpm_logs:
        measures += (_rpm_measure,)
    if replayer is not None:
        return replayer.run(seeds, measures, bar)
    return replay_flights(replay_job(env, detector, cache_dir), seeds, measures, workers, bar)


def replay_job(env: PropFaultEnv, detector: StreamingDetector, cache_dir=None) -> ReplayJob:
    return ReplayJob(env.settings, env.hop_samples, detector.loaded, _asked_window(detector),
                     detector.every_n_hops, None if cache_dir is None else str(cache_dir))


def _asked_window(detector: StreamingDetector) -> float | None:
    # The window in seconds that gives the detector's frames again (None: the model's own).
    return None if detector.model.fixed_frames else detector.window_s


def _baseline_measure(clip_s: float, detector, flight, samples, hop) -> dict:
    # The replay's own judge (ONNX Runtime where installed), which judges the clips several
    # times faster than torch does in one thread.
    return {"baseline_alarm_s": baseline_alarm(detector, samples, clip_s, worker_judge())}


def _rpm_measure(detector, flight, samples, hop) -> dict:
    # The ESC log of a flight with a break (what localisation reads); none for healthy ones.
    return {"rotor_rpm": None if flight.onset_s is None else rpm_per_hop(flight.recipe, hop)}


def _imbalance_measure(detector, flight, samples, hop) -> dict:
    return {"imbalance_db": imbalance_per_hop(samples, flight.sample_rate,
                                              flight.recipe["blades"], hop)}


def expected_healthy_s(flight_s: float, fault_probability: float, onset_window) -> float:
    """Healthy seconds a flight holds on average with no alarm: all of a healthy one, up to the
    break (uniform in the onset window) of a faulty one."""
    mean_onset = (onset_window[0] + onset_window[1]) / 2 * flight_s
    return (1 - fault_probability) * flight_s + fault_probability * mean_onset


def episodes_for_hours(hours: float, flight_s: float, fault_probability: float,
                       onset_window=(0.2, 0.8)) -> int:
    """Flights that give about ``hours`` healthy hours (run_hours tops up what chance leaves)."""
    if not (isinstance(hours, (int, float)) and math.isfinite(hours) and hours > 0):
        raise UserError(f"--hours: healthy flight-hours must be a number > 0, got {hours}")
    per_flight = expected_healthy_s(flight_s, fault_probability, onset_window)
    if per_flight <= 0:
        raise UserError("--hours: these flights hold no healthy time (fault probability 1 and "
                        "breaks at take-off)")
    return max(1, math.ceil(hours * 3600 / per_flight))


def healthy_hours_heard(flights: list) -> float:
    """Healthy hours of these flights if no alarm cut them short."""
    return outcome_metrics(flights, [None] * len(flights))["healthy_hours"]
