"""``diag latency --recordings``: the command line of diag/enrolment/recorded_latency.py, and
its table."""

from __future__ import annotations

import json

from propsim.io.errors import UserError

# Options of the twin flights' mode, which calibrates a rule; flown recordings judge by the
# model's own, so none of these has a meaning there.
TWIN_ONLY = ("airframe", "episodes", "hours", "workers", "cache", "calibration_episodes",
             "false_alarms_per_hour", "calibrate_by", "drift_by", "rule", "drift", "k", "n",
             "window_s", "plots")


def recorded_latency(args) -> int:
    from diag.enrolment.recorded_latency import DEFAULT_FLIGHT_S, measure_recorded_latency

    given = [f"--{name.replace('_', '-')}" for name in TWIN_ONLY
             if getattr(args, name, None) is not None]
    if args.no_field_baselines:
        given.append("--no-field-baselines")
    if args.every_n_hops != 1:
        given.append("--every-n-hops")
    if given:
        raise UserError(f"diag latency: --recordings flies the drone's own recordings under "
                        f"the model's detector.json; {', '.join(given)} belong to twin "
                        f"flights (--airframe)")
    flight_s = DEFAULT_FLIGHT_S if args.flight_s is None else args.flight_s
    result = measure_recorded_latency(args.model, args.recordings, blades=args.blades,
                                      flight_s=flight_s, seed=args.seed)
    print(json.dumps(result) if args.json else recorded_table(result))
    return 0


def recorded_table(r: dict) -> str:
    def cell(value, fmt):
        return "n/a" if value is None else fmt.format(value)

    unheard = (f", {r['recordings_unheard']} more with no rotor heard left out"
               if r["recordings_unheard"] else "")
    lines = [
        f"{r['flights_total']} flights of the drone's own recordings ({r['recordings']} "
        f"recordings, each used once{unheard}): {r['audio_hours']:.3f} h "
        f"({r['audio_s']:.0f} s) of real audio, {r['healthy_hours']:.3f} h of it healthy",
        f"{r['seams']} seams: {r['seam_note']}",
        f"judged by {r['model']} with its {r['rule']} threshold {r['threshold']:.3g} "
        f"({'calibrated by ' + r['calibrated_by'] if r['calibrated'] else 'not calibrated'}), "
        f"hops of {r['hop_s']:g} s",
        f"{'false alarms':<28}{r['false_alarms']:>10}  ({r['false_alarms_at_seams']} with a "
        f"seam in the window; {r['healthy_flights_with_an_alarm']} of "
        f"{r['healthy_flights']} healthy flights alarmed)",
        f"{'false alarms / h':<28}{cell(r['false_alarms_per_hour'], '{:.2f}'):>10}",
        f"{'  95% upper bound':<28}{cell(r['false_alarms_per_hour_upper95'], '{:.2f}'):>10}"
        f"  (resting on {r['healthy_hours']:.3f} h of healthy real audio)",
        f"{'broken flights':<28}{r['broken_flights']:>10}  ({r['blades']}-blade break of "
        f"{r['base']}, blades from {r['blades_from']}, injected at the rpm heard)",
        f"{'  heard':<28}{r['true_alarms']:>10}",
        f"{'  missed':<28}{cell(r['missed_rate'], '{:.1%}'):>10}",
        f"{'  median delay, s':<28}{cell(r['median_delay_s'], '{:.2f}'):>10}",
        f"{'  p95 delay, s':<28}{cell(r['p95_delay_s'], '{:.2f}'):>10}",
        f"{'  max delay, s':<28}{cell(r['max_delay_s'], '{:.2f}'):>10}",
    ]
    if r["not_broken"]:
        lines.append(f"{r['not_broken']} flight(s) meant to break stayed healthy: no blade-pass "
                     f"tone heard after the onset to put the break at")
    if r["caution"]:
        lines.append(f"caution: {r['caution']}")
    return "\n".join(lines)
