"""``diag latency --recordings``: the detector, as ``diag watch`` runs it, over flights made of
a drone's own held-out recordings (recorded_flights.py), some with a break injected.

The model's own settings judge (its ``detector.json``: the rule ``diag enroll`` set on the
drone's healthy sound, at the watch's hop); nothing is calibrated here and nothing is written,
so the figures are a test of that rule on audio it never heard. After every alarm the rule
starts afresh and listening goes on (the pilot acknowledged it), so each flight counts every
false alarm, not just its first: real audio is scarce, and an hour of it should count whole.

Accounting: an alarm at the end of a hop is a false alarm when the flight is healthy or the
blade had not yet broken; the first alarm after the break gives the delay, no alarm after it is
a miss. Healthy audio is the healthy flights and the heads of the broken ones, and the false
alarm rate is per hour of it, with the Poisson 95% upper bound of diag/online/latency_metrics.
An alarm whose window held a seam is also counted apart: a join of two recordings, not a
moment any real flight has.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from tqdm import tqdm

from diag.enrolment.recorded_flights import (
    Flight,
    break_flight,
    flight_audio,
    plan_flights,
    read_held_out,
    tail_bpf_hz,
)
from diag.enrolment.stand_ins import base_airframe
from diag.online.detect import DEFAULT_HOP_S, StreamingDetector, hop_probabilities
from diag.online.detector_file import check_hop
from diag.online.latency_metrics import upper_95
from propsim.io.console import progress_disabled
from propsim.io.errors import UserError

DEFAULT_FLIGHT_S = 60.0
DEFAULT_BLADES = 2
INJECTION_SEED_OFFSET = 7_919  # keeps the breaks' draws apart from the flights' order
SEAM_NOTE = ("one recording joined to the next is a seam, not a flight: the sound jumps there "
             "as no real flight's does")


def measure_recorded_latency(model_file, paths, blades: int | None = None,
                             flight_s: float = DEFAULT_FLIGHT_S, seed: int = 0,
                             broken_share: float = 0.5, hop_s: float = DEFAULT_HOP_S,
                             progress: bool | None = None) -> dict:
    """Fly the recordings under ``paths`` through the model's detector; a JSON-able dict."""
    if not (isinstance(flight_s, (int, float)) and np.isfinite(flight_s) and flight_s > 0):
        raise UserError(f"--flight-s: a flight length in seconds > 0, got {flight_s}")
    if not 0.0 <= broken_share <= 1.0:
        raise UserError(f"broken share: between 0 and 1, got {broken_share}")
    detector = StreamingDetector(model_file)
    check_hop(detector.calibration, hop_s, detector.loaded.path)
    if flight_s < detector.window_s:
        raise UserError(f"--flight-s: {flight_s:g} s is shorter than the detector's window of "
                        f"{detector.window_s:g} s")
    blades, blades_from, base = blades_to_break(detector.loaded, blades)
    rate = detector.features.sample_rate
    hop = int(round(hop_s * rate))
    recordings, read = read_held_out(paths, detector.features)
    flights = plan_flights(recordings, rate, flight_s, seed, broken_share)
    frame = base_airframe(blades, base)
    rng = np.random.default_rng(seed + INJECTION_SEED_OFFSET)
    rows = []
    for flight in tqdm(flights, desc="latency", unit="flight",
                       disable=progress_disabled(progress)):
        audio, heard = flight_audio(flight, read), None
        if flight.onset_s is not None:
            try:
                audio, heard = break_flight(audio, rate, flight.onset_s, flight.kind, blades,
                                            frame, rng, tail_bpf_hz(flight, recordings, rate))
            except UserError:  # no blade-pass tone in the tail: it stays healthy, and says so
                heard = {"not_broken": "no blade-pass tone heard after the onset"}
        ps = hop_probabilities(detector, audio, hop)
        alarms = [(i + 1) * hop / rate for i in alarm_hops(detector.rule, ps)]
        rows.append(flight_row(flight, rate, alarms, heard, detector.window_s))
    result = {
        "model": detector.loaded.path or detector.loaded.name, "model_name": detector.loaded.name,
        **detector.rule.describe(), "calibrated": detector.calibration is not None,
        "calibrated_by": (detector.calibration or {}).get("calibrated_by"),
        "hop_s": hop_s, "window_s": detector.window_s, "flight_s": flight_s, "seed": seed,
        "blades": blades, "blades_from": blades_from, "base": frame.name,
        "recordings": sum(r.heard for r in recordings),
        "recordings_unheard": sum(not r.heard for r in recordings),
        "audio_s": round(sum(f.n_samples for f in flights) / rate, 3),
        "audio_hours": round(sum(f.n_samples for f in flights) / rate / 3600, 6),
        **summary(rows), "seam_note": SEAM_NOTE,
        "caution": enrolled_overlap(detector.loaded, [r.path for r in recordings]),
        "flights": rows,
    }
    return result


def blades_to_break(loaded, blades: int | None) -> tuple[int, str, str | None]:
    """Blades per propeller of the break, where that came from, and the base airframe: the
    user's --blades, else the model's enrolment record, else the default."""
    enrolment = (loaded.train_config or {}).get("enrolment") or {}
    config = enrolment.get("config") or {}
    base = config.get("base") if isinstance(config.get("base"), str) else None
    if blades is not None:
        source = "--blades"
    elif isinstance(config.get("blades"), int) and not isinstance(config.get("blades"), bool):
        blades, source = config["blades"], "the model's enrolment"
    else:
        blades, source = DEFAULT_BLADES, "the default (give --blades)"
    if isinstance(blades, bool) or not isinstance(blades, int) or not 1 <= blades <= 8:
        raise UserError(f"blades: 1 to 8 blades per propeller, got {blades!r}")
    return blades, source, base


def alarm_hops(rule, ps) -> list[int]:
    """Every hop at which ``rule`` alarms over the per-hop P(faulty) ``ps`` (NaN: not judged,
    as the online detector skips it), the rule started afresh after each alarm."""
    rule.reset()
    hits = []
    for i, p in enumerate(ps):
        if np.isnan(p):
            continue
        if rule.update(p)[1]:
            hits.append(i)
            rule.reset()
    rule.reset()
    return hits


def flight_row(flight: Flight, rate: int, alarms: list[float], heard: dict | None,
               window_s: float) -> dict:
    """One flight's outcome: its alarms, which were false, which fell on a seam, the delay."""
    broken = flight.onset_s is not None and not (heard or {}).get("not_broken")
    onset = flight.onset_s if broken else None
    false = [a for a in alarms if onset is None or a <= onset]
    after = [a for a in alarms if onset is not None and a > onset]
    seams = [s / rate for s in flight.seams]
    at_seams = [a for a in false if any(a - window_s <= s <= a for s in seams)]
    return {"flight": flight.index, "seconds": round(flight.n_samples / rate, 3),
            "recordings": [Path(p).name for p in flight.paths], "seams": len(seams),
            "onset_s": onset, "kind": flight.kind if broken else None,
            "injected": heard, "alarms_s": [round(a, 3) for a in alarms],
            "first_alarm_s": round(alarms[0], 3) if alarms else None,
            "false_alarms": len(false), "false_alarms_at_seams": len(at_seams),
            "healthy_s": round(flight.n_samples / rate if onset is None else onset, 3),
            "delay_s": round(after[0] - onset, 3) if after else None}


def summary(rows: list[dict]) -> dict:
    """The figures over every flight, and the hours they rest on."""
    broken = [r for r in rows if r["onset_s"] is not None]
    delays = [r["delay_s"] for r in broken if r["delay_s"] is not None]
    false_alarms = sum(r["false_alarms"] for r in rows)
    hours = sum(r["healthy_s"] for r in rows) / 3600
    return {"flights_total": len(rows), "healthy_flights": len(rows) - len(broken),
            "broken_flights": len(broken),
            "not_broken": sum(bool((r["injected"] or {}).get("not_broken")) for r in rows),
            "seams": sum(r["seams"] for r in rows), "healthy_hours": round(hours, 6),
            "false_alarms": false_alarms,
            "false_alarms_at_seams": sum(r["false_alarms_at_seams"] for r in rows),
            "false_alarms_per_hour": false_alarms / hours if hours else None,
            "false_alarms_per_hour_upper95": upper_95(false_alarms, hours),
            "healthy_flights_with_an_alarm": sum(r["onset_s"] is None and r["false_alarms"] > 0
                                                 for r in rows),
            "true_alarms": len(delays), "missed": len(broken) - len(delays),
            "missed_rate": (len(broken) - len(delays)) / len(broken) if broken else None,
            "median_delay_s": float(np.median(delays)) if delays else None,
            "p95_delay_s": float(np.percentile(delays, 95)) if delays else None,
            "max_delay_s": float(np.max(delays)) if delays else None}


def enrolled_overlap(loaded, paths: list[str]) -> str | None:
    """One line when some of these recordings are the ones the model was enrolled on."""
    enrolment = (loaded.train_config or {}).get("enrolment") or {}
    enrolled = {_resolved(r.get("path")) for r in enrolment.get("recordings") or []
                if isinstance(r, dict) and isinstance(r.get("path"), str)}
    shared = sum(_resolved(p) in enrolled for p in paths)
    if not shared:
        return None
    return (f"{shared} of these {len(paths)} recordings were enrolled on: the figures are not "
            f"held out")


def _resolved(path: str | None) -> str | None:
    return None if path is None else str(Path(path).resolve())
