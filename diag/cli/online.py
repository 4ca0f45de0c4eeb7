"""``diag latency``, ``diag watch`` and ``diag stream-windows``: the streaming detector, its
alarm settings and the windows it is tuned on."""

from __future__ import annotations

import json

from diag.cli.common import _positive
from diag.online.latency_calibration import (
    CRITERIA,
    DEFAULT_CRITERION,
    DEFAULT_DRIFT_BY,
    DRIFT_CHOICES,
)
from diag.online.latency_metrics import TARGETS
from propsim.io.errors import UserError


def _rule_args(p, watching: bool) -> None:
    mine = "the one diag latency calibrated for this model, else " if watching else ""
    p.add_argument("--rule", default=None, choices=("cusum", "k_of_n"),
                   help=f"decision rule (default: {mine}cusum on the log-odds)")
    drift = (f"{mine}0" if watching else
             "chosen with the threshold on the calibration flights")
    p.add_argument("--drift", type=float, default=None,
                   help=f"cusum: log-odds subtracted per hop (default: {drift})")
    p.add_argument("--k", type=int, default=None,
                   help=f"k_of_n: high hops needed (default: {mine}3)")
    p.add_argument("--n", type=int, default=None,
                   help=f"k_of_n: out of the last n (default: {mine}5)")
    p.add_argument("--window-s", type=float, default=None,
                   help=f"seconds of audio the model judges (default: {mine}the model's own)")


def _rule_settings(args, rule: str) -> dict:
    names = ("drift",) if rule == "cusum" else ("k", "n")
    return {n: getattr(args, n) for n in names if getattr(args, n) is not None}


def _latency_args(p) -> None:
    p.add_argument("--model", required=True, metavar="MODEL.pt",
                   help="model file; twin flights write its calibrated alarm settings beside "
                        "it, --recordings judges by those already there")
    p.add_argument("--airframe", nargs="+", default=None, metavar="AIRFRAME.yaml",
                   help="airframe file(s) the twin flights draw from (this or --recordings)")
    p.add_argument("--recordings", nargs="+", default=None, metavar="DIR|FILE",
                   help="instead of twin flights: the drone's held-out healthy recordings, "
                        "joined into flights (each used once), half of them with a break "
                        "injected; judged by the model's own detector.json, nothing written")
    p.add_argument("--blades", type=int, default=None,
                   help="with --recordings: blades per propeller of the injected break "
                        "(default: the model's enrolment, else 2)")
    p.add_argument("--episodes", type=int, default=None, metavar="N",
                   help="reported flights (needed unless --hours is given)")
    p.add_argument("--hours", type=float, default=None, metavar="H",
                   help="run reported flights until they hold at least H healthy flight-hours")
    p.add_argument("--workers", type=int, default=None, metavar="W",
                   help="processes that replay flights (default 1: on a busy machine more lose "
                        "to their start-up and to each other; try one per idle core)")
    p.add_argument("--cache", metavar="DIR",
                   help="keep rendered flights in DIR by recipe; a rerun skips rendering them")
    p.add_argument("--no-field-baselines", action="store_true",
                   help="skip PX4-like, CUSUM and Page-Hinkley on the shaft-order metric")
    p.add_argument("--calibration-episodes", type=int, default=None, metavar="N",
                   help="flights (other seeds) that choose the threshold (default: as --episodes, "
                        "and at least enough to show the false-alarm target: about 3 / R "
                        "healthy hours, 6 h at the default)")
    p.add_argument("--false-alarms-per-hour", type=float, default=None, metavar="R",
                   help=f"false-alarm target the calibration flights must show (default "
                        f"{TARGETS['false_alarms_per_hour']:g})")
    # None when not given, so --recordings can refuse them (recorded_latency.TWIN_ONLY)
    p.add_argument("--calibrate-by", choices=tuple(CRITERIA), default=None,
                   help="hold within the target the exact Poisson 95%% upper bound of the "
                        "calibration flights' false alarms per hour (upper_95, default: needs "
                        "about 3 / R healthy calibration hours) or the rate itself (rate: a "
                        "quick look; new flights then alarm about once per calibration span)")
    p.add_argument("--drift-by", choices=DRIFT_CHOICES, default=None,
                   help="CUSUM drift chosen on calibration flights: the one with most room "
                        "under the delay and miss targets, or least over the worst where none "
                        "is within them all (targets, default), or fewest misses")
    p.add_argument("--seed", type=int, default=0,
                   help="root seed: twin flights use seed, seed+1, ...; --recordings: their "
                        "order and the breaks (default 0)")
    p.add_argument("--flight-s", type=float, default=None,
                   help="flight length, s (default 30; with --recordings 60, a longer "
                        "recording is one flight alone)")
    p.add_argument("--every-n-hops", type=int, default=1,
                   help="run the model every n-th hop (default 1)")
    _rule_args(p, watching=False)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plots", metavar="DIR", help="write operating_curve.png into DIR")


def _latency(args) -> int:
    from diag.online.detector_file import check_kept_settings, write_detector_file
    from diag.online.latency import measure_latency
    if args.recordings is not None:
        from diag.cli.recorded_latency import recorded_latency

        return recorded_latency(args)
    if args.airframe is None:
        raise UserError("diag latency: give --airframe (twin flights) or --recordings (the "
                        "drone's own held-out recordings)")
    if args.blades is not None:
        raise UserError("diag latency: --blades goes with --recordings; twin flights take "
                        "the blades of their airframe")
    if args.flight_s is None:
        args.flight_s = 30.0
    if args.episodes is None and args.hours is None:
        raise UserError("diag latency: give --episodes N or --hours H")
    workers = 1 if args.workers is None else _positive(args.workers, "workers")
    rule = args.rule or "cusum"
    check_kept_settings(args.every_n_hops, args.window_s)  # what the detector file will hold
    result = measure_latency(args.model, args.airframe, args.episodes, seed=args.seed,
                             hours=args.hours, workers=workers, cache_dir=args.cache,
                             field_baselines=not args.no_field_baselines,
                             flight_s=args.flight_s, rule=rule,
                             rule_settings=_rule_settings(args, rule),
                             calibration_episodes=args.calibration_episodes,
                             window_s=args.window_s, every_n_hops=args.every_n_hops,
                             plots=args.plots,
                             criterion=args.calibrate_by or DEFAULT_CRITERION,
                             drift_by=args.drift_by or DEFAULT_DRIFT_BY,
                             target_false_alarms_per_hour=(
                                 TARGETS["false_alarms_per_hour"]
                                 if args.false_alarms_per_hour is None
                                 else args.false_alarms_per_hour))
    result["detector_file"] = str(write_detector_file(args.model, result))
    print(json.dumps(result) if args.json else _latency_table(result))
    return 0


def _latency_table(r: dict) -> str:
    def cell(value, fmt):
        return "n/a" if value is None else fmt.format(value)

    rows = [("median delay, s", "median_delay_s", "{:.2f}"),
            ("p95 delay, s", "p95_delay_s", "{:.2f}"),
            ("max delay, s", "max_delay_s", "{:.2f}"), ("missed", "missed_rate", "{:.1%}"),
            ("false alarms / h", "false_alarms_per_hour", "{:.2f}"),
            ("  95% upper bound", "false_alarms_per_hour_upper95", "{:.2f}"),
            ("ARL0, h", "arl0_hours", "{:.1f}"), ("  95% lower bound", "arl0_hours_lower_95",
                                                  "{:.1f}")]
    lines = [f"{r['episodes']} flights ({r['faulty_flights']} broke), {r['healthy_hours']:.2f} h "
             f"of healthy flight; {r['rule']} threshold {r['threshold']:.3g}",
             f"({r['calibration']['note']})", f"{'':<20}{'streaming':>12}{'6 s clips':>12}"]
    for name, key, fmt in rows:
        lines.append(f"{name:<20}{cell(r.get(key), fmt):>12}"
                     f"{cell(r['baseline'].get(key), fmt):>12}")
    for name, m in r.get("by_condition", {}).items():
        lines.append(f"{name}: {m['true_alarms']} of {m['faulty_flights']} heard, median "
                     f"{cell(m['median_delay_s'], '{:.2f}')} s, p95 "
                     f"{cell(m['p95_delay_s'], '{:.2f}')} s, missed "
                     f"{cell(m['missed_rate'], '{:.1%}')}")
    for name, m in r.get("baselines", {}).items():
        lines.append(f"baseline {name}: median {cell(m['median_delay_s'], '{:.2f}')} s, p95 "
                     f"{cell(m['p95_delay_s'], '{:.2f}')} s, missed "
                     f"{cell(m['missed_rate'], '{:.1%}')}, false alarms / h "
                     f"{cell(m['false_alarms_per_hour'], '{:.2f}')}")
    for key in ("plot", "severity_plot"):
        if r.get(key):
            lines.append(f"wrote {r[key]}")
    lines.append(f"wrote {r['detector_file']}: diag watch and StreamingDetector use these "
                 f"settings for this model from now on")
    return "\n".join(lines)


def _watch_args(p) -> None:
    p.add_argument("--model", required=True, metavar="MODEL.pt",
                   help="model file that listens, or an .onnx from diag export (ONNX Runtime, "
                        "no torch)")
    p.add_argument("file", metavar="FILE.wav", help="a recording of a flight")
    p.add_argument("--threshold", type=float, default=None,
                   help="the rule's threshold (default: the one diag latency calibrated for this "
                        "model, else the rule's own: cusum 10, k_of_n 0.5)")
    p.add_argument("--hop-s", type=float, default=0.1, help="audio per update (default 0.1 s)")
    _rule_args(p, watching=True)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plots", metavar="DIR", help="write watch.png (P(faulty), the alarm) into DIR")
    p.add_argument("--rpm-log", metavar="CSV", help="ESC rpm log (time_s, one rpm column per "
                   "rotor): name the rotor that broke")
    p.add_argument("--rotors", type=int, default=None,
                   help="rotor count the --rpm-log must have (only with --rpm-log)")
    p.add_argument("--blades", type=int, default=2,
                   help="blades per propeller, for the shaft rate heard without a log (default 2)")


def _watch(args) -> int:
    from pathlib import Path

    from diag.online.detect import StreamingDetector
    from diag.online.detector_file import (
        RULE_KEYS,
        calibrated_hop_s,
        check_hop,
        chosen_rule,
        describe_settings,
        detector_path,
        hop_matches,
        read_detector_file,
    )
    from diag.online.watch import check_hop_s, judged_windows, plot_trace, watch_trace

    check_hop_s(args.hop_s)
    record = read_detector_file(args.model)
    name = args.rule or (record["rule"] if record else "cusum")
    for other in ("drift", "k", "n"):
        if getattr(args, other) is not None and other not in RULE_KEYS[name]:
            raise UserError(f"--{other}: not a setting of the {name} rule (it has "
                            f"{', '.join(RULE_KEYS[name])})")
    given = {k: v for k, v in {"threshold": args.threshold,
                               **_rule_settings(args, name)}.items() if v is not None}
    note = ""
    # At another hop a file's settings are refused, unless the whole rule is the user's: then
    # the file is set aside (its window and every_n_hops too), and the line says so.
    if record is not None and set(given) == set(RULE_KEYS[name]) \
            and not hop_matches(record, args.hop_s):
        note = (f"; {detector_path(args.model)} not used: calibrated at hops of "
                f"{calibrated_hop_s(record):g} s")
        record = None
    check_hop(record, args.hop_s, args.model)  # before the rpm log and the stream
    rule, sources = chosen_rule(record, name, given)
    detector = StreamingDetector(args.model, args.window_s, rule, calibrated=record is not None)
    from diag.online.which_rotor import checked_log, which_rotor

    if record is not None and record["rule"] != name:
        note += f"; {detector_path(args.model)} holds a {record['rule']} rule"
    if record is not None and args.window_s is not None and \
            abs(detector.window_s - record["window_s"]) > 1e-9:
        note += (f"; calibrated for windows of {record['window_s']:g} s, judged here in "
                 f"{detector.window_s:g} s")
    fs = detector.features.sample_rate
    log = checked_log(args.file, fs, args.rpm_log, args.rotors, args.blades)  # before streaming
    trace = watch_trace(detector, args.file, args.hop_s)
    if log is None:
        where = which_rotor(args.file, trace.alarm_s, fs, args.hop_s, None, args.blades)
    else:
        from diag.online.rpm_log import rotor_from_log

        where = rotor_from_log(log, trace.alarm_s, args.hop_s)
    settings_line = describe_settings(detector.rule, record, sources) + note
    plot = None
    if args.plots:
        plot = plot_trace(trace, Path(args.plots) / "watch.png",
                          f"{detector.loaded.name} ({Path(args.model).name}) on "
                          f"{Path(args.file).name}", detector.threshold,
                          detector.rule.describe()["rule"])
    if args.json:
        print(json.dumps({"path": args.file, "alarm_s": trace.alarm_s,
                          **detector.rule.describe(),
                          "calibrated": set(sources.values()) == {"calibrated"},
                          "settings_from": sources,
                          "window_s": detector.window_s, "every_n_hops": detector.every_n_hops,
                          **where, **({"plot": str(plot)} if plot else {})}))
        return 0
    if trace.alarm_s is None and detector.every_n_hops > 1:
        print(f"no alarm: {args.file} sounds healthy in the {judged_windows(trace)} windows "
              f"judged (one hop in {detector.every_n_hops}) ({settings_line})")
    elif trace.alarm_s is None:
        print(f"no alarm: {args.file} sounds healthy throughout ({settings_line})")
    else:
        print(f"alarm at {trace.alarm_s:.2f} s: {args.file} ({settings_line}); {where['where']}")
    if plot:
        print(f"wrote {plot}")
    return 0


def _stream_windows_args(p) -> None:
    p.add_argument("airframe", help="the target airframe's YAML (its twin), or a built-in name")
    p.add_argument("--out", required=True, metavar="DIR", help="dataset folder to write")
    p.add_argument("--clips-per-class", type=int, default=300,
                   help="windows per class (default 300)")
    p.add_argument("--clip-s", type=float, default=1.0,
                   help="window length, s (default 1; with --finetune: the model's training "
                        "window)")
    p.add_argument("--seed", type=int, default=11, help="seed of the renders (default 11)")
    p.add_argument("--finetune", metavar="MODEL.pt", help="then fine-tune this model on it")
    p.add_argument("--model-out", metavar="OUT.pt",
                   help="where the fine-tuned model goes (needed with --finetune)")


def _stream_windows(args) -> int:
    from diag.online.stream_windows import run

    return run(args)
