"""`diag` command line: each subcommand is a small function registered in ``COMMANDS``.

To add one (``run``, ``latency``, ...), write ``_x_args(parser)`` and ``_x(args) -> int`` and
add a row to ``COMMANDS``; ``main`` does parsing, errors and exit codes for all of them.
Bad input is one line on stderr, ``diag: error: ...``, and exit status 2; ``--json`` prints
exactly one JSON value on stdout.
"""

from __future__ import annotations

import json
import math
import os
import sys
from collections.abc import Callable
from typing import NamedTuple

from propsim.io.console import OneLineParser, run_reporting_errors
from propsim.io.errors import UserError


class Command(NamedTuple):
    help: str
    add_arguments: Callable
    run: Callable


def _pretrain_args(p) -> None:
    p.add_argument("--data", nargs="+", required=True, metavar="DIR", help="dataset folder(s)")
    p.add_argument("--out", required=True, metavar="MODEL.pt", help="model file to write")
    p.add_argument("--model", default="propnet", choices=("propnet", "paper_cnn"),
                   help="architecture: our propnet or the paper's paper_cnn (default propnet)")
    p.add_argument("--epochs", type=int, default=40, help="most epochs (default 40)")
    p.add_argument("--seed", type=int, default=0, help="seed of splits and training (default 0)")
    p.add_argument("--classes", default="binary", choices=("binary", "three"),
                   help="healthy/faulty, or healthy/prop_a/prop_b (default binary)")
    p.add_argument("--order-bpf-hz", type=float, default=0.0, metavar="HZ",
                   help="computed order tracking: read every clip at constant blade-pass angle, "
                        "as if its blade-pass tone were HZ (default 0: the plain spectrogram)")
    p.add_argument("--val-whole-airframes", action="store_true",
                   help="in a fleet folder (3 or more airframes), validate on whole airframes "
                        "held out of training rather than on clips of the same airframes")
    _noise_args(p, "also train on a copy of every training clip with this noise mixed in",
                "none")
    _force_arg(p)


def _force_arg(p) -> None:
    p.add_argument("--force", action="store_true",
                   help="replace an existing --out file that is not a model file (default: refuse)")


def _pretrain(args) -> int:
    from diag.core.model_file import check_model_output
    from diag.core.train import TrainConfig, pretrain

    check_model_output(args.out, args.data, args.force)
    cfg = TrainConfig(model=args.model, epochs=_positive(args.epochs, "epochs"), seed=args.seed,
                      classes=args.classes,
                      features={"order_bpf_hz": args.order_bpf_hz} if args.order_bpf_hz else {},
                      val_whole_airframes=args.val_whole_airframes, **_noise_settings(args))
    result = pretrain(args.data, args.out, cfg)
    m = result["metrics"]
    print(f"wrote {args.out}: {args.model}, {m['n_train']} training clips, best epoch "
          f"{m['best_epoch']}, validation accuracy {m.get('val_accuracy', float('nan')):.4f}")
    _say_noise(m)
    return 0


def _finetune_args(p) -> None:
    p.add_argument("--model", default=None, metavar="MODEL.pt",
                   help="pretrained model file (default: the fleet model shipped in the package)")
    p.add_argument("--data", nargs="+", required=True, metavar="DIR",
                   help="dataset folder(s) of the new airframe: real clips, injected faults "
                        "(diag inject), twin clips (propsim generate)")
    p.add_argument("--shots", type=int, default=None, metavar="K",
                   help="clips per class; the rest are scored (default: train on every clip, "
                        "20%% of each folder and class held out for validation)")
    p.add_argument("--out", required=True, metavar="MODEL.pt", help="model file to write")
    p.add_argument("--head-only", action="store_true", help="train the new head alone")
    p.add_argument("--epochs", type=int, default=None, help="epochs (default 20)")
    p.add_argument("--seed", type=int, default=0, help="seed of splits and training (default 0)")
    _noise_args(p, "also train on a copy of every training clip with this noise mixed in (the "
                   "clips held out are never mixed)", "none")
    _force_arg(p)
    p.add_argument("--stream-windows", metavar="AIRFRAME.yaml",
                   help="then tune the model further on windows of this airframe (the drone's "
                        "twin) as the streaming detector hears them: a break inside the window; "
                        "what makes diag latency's delays short")
    p.add_argument("--stream-clips", type=int, default=300, metavar="N",
                   help="stream windows per class (default 300)")
    p.add_argument("--stream-data", metavar="DIR",
                   help="where the stream windows go (default: OUT.stream_windows; reused)")


SHIPPED_JUDGES = ("; it has never heard your drone, and it calls many clips of real healthy "
                  "drones faulty (docs/real_recordings.md): fine-tune it on your own clips "
                  "first (diag finetune)")


def _model_or_shipped(args, judging: bool = True) -> None:
    """``--model`` left out: the shipped fleet model, named in one line on stderr (stdout stays
    one JSON value under --json); where it judges a user's clips, the line says how far to
    trust it."""
    if args.model is not None:
        return
    from diag.core.model_file import load_model
    from diag.core.shipped_model import describe_shipped, shipped_model_path

    args.model = str(shipped_model_path())
    print(f"diag: no --model given: using the shipped fleet model ({args.model}: "
          f"{describe_shipped(load_model(args.model).train_config)})"
          f"{SHIPPED_JUDGES if judging else ''}", file=sys.stderr)


def _finetune(args) -> int:
    _model_or_shipped(args, judging=False)
    code = _finetune_clips(args)
    if args.stream_windows:
        from diag.online.stream_windows import finetune_stream

        data = args.stream_data or f"{args.out}.stream_windows"
        n = _positive(args.stream_clips, "stream-clips")
        result = finetune_stream(args.out, args.stream_windows, args.out, data, n,
                                 max(1, n // 10), seed=args.seed + 11)
        print(f"tuned {args.out} on {n} stream windows per class of {args.stream_windows} "
              f"({data}); validation accuracy {result['metrics'].get('val_accuracy', 0):.4f}")
    return code


def _finetune_clips(args) -> int:
    from diag.core.cautions import training_cautions
    from diag.core.data import load_datasets
    from diag.core.model_file import check_model_output, load_model
    from diag.core.train import finetune, finetune_all, finetune_config

    check_model_output(args.out, [args.model, *args.data], args.force)
    extra = {} if args.epochs is None else {"epochs": _positive(args.epochs, "epochs")}
    cfg = finetune_config(head_only=args.head_only, seed=args.seed, **extra,
                          **_noise_settings(args))
    if args.shots is None:
        result = finetune_all(args.model, args.data, args.out, cfg)
        m = result["metrics"]
        held = (f" ({m['n_val']} more held out for validation, accuracy "
                f"{m['val_accuracy']:.4f})" if m["n_val"] else "")
        print(f"wrote {args.out}: fine-tuned on {m['n_train']} clips{held}; evidence, all "
              f"{m['n_train'] + m['n_val']}: {_evidence_line(result['train'], result['val'])}")
    else:
        result = finetune(args.model, load_datasets(args.data), _positive(args.shots, "shots"),
                          args.out, cfg)
        test = result["metrics"].get("test")
        tail = f"; accuracy on the other {test['n']} clips {test['accuracy']:.4f}" if test else ""
        print(f"wrote {args.out}: fine-tuned on {args.shots} clips per class{tail}")
    _say_noise(result["metrics"])
    classes = load_model(args.out).classes
    for line in training_cautions(result["train"], result["val"], classes):
        print(line)
    return 0


def _evidence_line(*parts) -> str:
    from diag.core.data import evidence_counts

    counts = evidence_counts(parts[0].subset(c for p in parts for c in p.clips))
    return ", ".join(f"{kind} {'/'.join(f'{n} {label}' for label, n in labels.items())}"
                     for kind, labels in counts.items())


def _inject_args(p) -> None:
    p.add_argument("--data", required=True, metavar="DIR", help="dataset with healthy clips")
    p.add_argument("--airframe", required=True, metavar="AIRFRAME.yaml",
                   help="the drone's twin (propsim fit) or an airframe with its propellers")
    p.add_argument("--out", required=True, metavar="DIR", help="dataset folder to write")
    p.add_argument("--per-clip", type=int, default=2,
                   help="faulty clips per healthy clip (default 2)")
    p.add_argument("--min-signature-db", type=float, default=None, metavar="DB",
                   help="leave out faults quieter than this against the clip's noise (0 is a "
                        "3 dB rise at the broken rotor's shaft orders; default: keep all)")
    p.add_argument("--seed", type=int, default=0, help="seed of the injection draws (default 0)")


def _inject(args) -> int:
    from pathlib import Path

    import yaml

    from diag.recordings.inject import inject_dataset
    from propsim.datasets.airframe import load_airframe

    made = inject_dataset(args.data, load_airframe(args.airframe), args.out,
                          _positive(args.per_clip, "per-clip"), args.seed,
                          min_signature_db=args.min_signature_db)
    drops = yaml.safe_load((Path(args.out) / "dataset.yaml").read_text())["drops"]
    print(f"wrote {args.out}/manifest.csv: {len(made)} injected faulty clips of "
          f"{drops['faults_drawn']} drawn (evidence: injected, not recorded breaks)")
    left_out = {f"below --min-signature-db {args.min_signature_db:g}":
                drops["faults_below_min_signature_db"],
                "on clips with no blade-pass tone heard": drops["faults_on_clips_skipped"]}
    if any(left_out.values()):
        reasons = ", ".join(f"{n} {why}" for why, n in left_out.items() if n)
        print(f"left out {drops['faults_drawn'] - len(made)} of {drops['faults_drawn']} faults: "
              f"{reasons} (each clip in {Path(args.out) / 'dataset.yaml'})")
    return 0


def _evaluate_args(p) -> None:
    p.add_argument("--model", default=None, metavar="MODEL.pt",
                   help="model file to score (default: the shipped fleet model)")
    p.add_argument("--data", required=True, metavar="DIR", help="dataset folder with labels")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plots", metavar="DIR", help="write confusion.png into DIR")


def _evaluate(args) -> int:
    from diag.core.evaluate import evaluate, format_table

    _model_or_shipped(args)
    result = evaluate(args.model, args.data, plots=args.plots)
    print(json.dumps(result) if args.json else format_table(result))
    return 0


def _predict_args(p) -> None:
    p.add_argument("--model", default=None, metavar="MODEL.pt",
                   help="model file that judges, or an .onnx from diag export (ONNX Runtime, "
                        "no torch) (default: the shipped fleet model)")
    p.add_argument("files", nargs="+", metavar="FILE",
                   help="audio files; each is judged on its own, an unreadable one is reported "
                        "and the exit status is then 2")
    p.add_argument("--json", action="store_true", help="print one JSON list")


def _predict(args) -> int:
    from diag.core.open_model import is_onnx

    _model_or_shipped(args)
    if is_onnx(args.model):  # ONNX Runtime, no torch imported
        from diag.core.onnx_model import predict
    else:
        from diag.core.evaluate import predict

    rows = predict(args.model, args.files)
    failed = [row for row in rows if "error" in row]
    if args.json:
        print(json.dumps(rows))
    else:
        for row in rows:
            if "error" in row:
                continue
            if row["predicted"] is None:
                print(f"{'-':<8} {'':<16}{row['path']}  ({row['note']})")
            else:
                print(f"{row['predicted']:<8} p_faulty {row['p_faulty']:.4f}  {row['path']}")
    for row in failed:
        print(f"diag: error: {row['error']}", file=sys.stderr)
    if failed and len(rows) > 1:
        print(f"diag: error: {len(failed)} of {len(rows)} files could not be judged",
              file=sys.stderr)
    return 2 if failed else 0


def _export_args(p) -> None:
    p.add_argument("--model", required=True, metavar="MODEL.pt", help="model file to export")
    p.add_argument("--out", required=True, metavar="MODEL.onnx", help="ONNX file to write")
    p.add_argument("--int8", action="store_true",
                   help="statically quantised to int8 (needs --calibration)")
    p.add_argument("--calibration", nargs="+", metavar="FILE",
                   help="audio files or folders whose clips set the int8 activation ranges")


def _export(args) -> int:
    from diag.core.onnx_export import export_onnx
    from diag.online.detector_file import carry_detector_file

    out = export_onnx(args.model, args.out, args.int8, args.calibration or ())
    print(f"wrote {out}: {'int8' if args.int8 else 'fp32'}, {out.stat().st_size / 1024:.0f} KiB, "
          f"input: spectrogram windows (diag.core.numpy_features makes them)")
    carried = carry_detector_file(args.model, out)
    if carried:
        print(f"wrote {carried}: the alarm settings diag latency calibrated for {args.model}")
    return 0


def _run_args(p) -> None:
    p.add_argument("experiment", nargs="?", metavar="EXPERIMENT",
                   help="experiment file, or a built-in by name: quickstart, paper, real_bebop, "
                        "transfer "
                        "(default: quickstart)")
    p.add_argument("--recordings", metavar="DIR",
                   help="real-recordings root for a kind: real experiment (default: the "
                        "file's recordings.root, or $PROPDIAG_REALDATA)")


def _run(args) -> int:
    from diag.experiments.common import report_headline
    from diag.experiments.paper.run import run_experiment
    from diag.experiments.real.config import is_real_experiment
    from diag.experiments.transfer.config import is_transfer_experiment

    if is_transfer_experiment(args.experiment):
        from diag.experiments.transfer.run import run_transfer

        run_dir = run_transfer(args.experiment)
    elif is_real_experiment(args.experiment):
        from diag.experiments.real.run import run_real

        run_dir = run_real(args.experiment, args.recordings)
        if run_dir is None:
            return 0  # skipped, and said why
    else:
        run_dir = run_experiment(args.experiment)
    headline = report_headline((run_dir / "report.md").read_text())
    if headline:
        print(headline + "\n")
    print(f"wrote {run_dir / 'report.md'} and {run_dir / 'metrics.json'}")
    return 0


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
                   help="model file; its calibrated alarm settings are written beside it")
    p.add_argument("--airframe", nargs="+", required=True, metavar="AIRFRAME.yaml",
                   help="airframe file(s) the flights draw from")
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
                   help="flights (other seeds) that choose the threshold (default: as --episodes)")
    p.add_argument("--false-alarms-per-hour", type=float, default=None, metavar="R",
                   help="false-alarm target the calibration flights must hold (default 1)")
    p.add_argument("--calibrate-by", choices=("rate", "upper_95"), default="rate",
                   help="hold the calibration flights' false alarms per hour (rate, default) or "
                        "their exact Poisson 95%% upper bound (upper_95: needs about 3 / R "
                        "healthy calibration hours) within the target")
    p.add_argument("--drift-by", choices=("misses", "targets"), default="misses",
                   help="CUSUM drift chosen on calibration flights for fewest misses (default) "
                        "or, among those within the delay and miss targets, the fastest")
    p.add_argument("--seed", type=int, default=0,
                   help="root seed: flights use seed, seed+1, ... (default 0)")
    p.add_argument("--flight-s", type=float, default=30.0, help="flight length (default 30)")
    p.add_argument("--every-n-hops", type=int, default=1,
                   help="run the model every n-th hop (default 1)")
    _rule_args(p, watching=False)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plots", metavar="DIR", help="write operating_curve.png into DIR")


def _latency(args) -> int:
    from diag.online.detector_file import write_detector_file
    from diag.online.latency import measure_latency
    if args.episodes is None and args.hours is None:
        raise UserError("diag latency: give --episodes N or --hours H")
    workers = 1 if args.workers is None else _positive(args.workers, "workers")
    rule = args.rule or "cusum"
    result = measure_latency(args.model, args.airframe, args.episodes, seed=args.seed,
                             hours=args.hours, workers=workers, cache_dir=args.cache,
                             field_baselines=not args.no_field_baselines,
                             flight_s=args.flight_s, rule=rule,
                             rule_settings=_rule_settings(args, rule),
                             calibration_episodes=args.calibration_episodes,
                             window_s=args.window_s, every_n_hops=args.every_n_hops,
                             plots=args.plots, criterion=args.calibrate_by,
                             drift_by=args.drift_by,
                             **_false_alarm_target(args.false_alarms_per_hour))
    result["detector_file"] = str(write_detector_file(args.model, result))
    print(json.dumps(result) if args.json else _latency_table(result))
    return 0


def _false_alarm_target(rate: float | None) -> dict:
    if rate is None:
        return {}
    if not (math.isfinite(rate) and rate > 0):
        raise UserError(f"--false-alarms-per-hour: a number > 0, got {rate}")
    return {"target_false_alarms_per_hour": rate}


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
    p.add_argument("--rotors", type=int, default=None, help="rotor count the log must have")
    p.add_argument("--blades", type=int, default=2,
                   help="blades per propeller, for the shaft rate heard without a log (default 2)")


def _watch(args) -> int:
    from pathlib import Path

    from diag.online.detect import StreamingDetector
    from diag.online.detector_file import calibrated_rule, describe_settings, read_detector_file
    from diag.online.rules import make_rule
    from diag.online.watch import plot_trace, watch_trace

    record = read_detector_file(args.model)
    rule = None
    if record is None or (args.rule or record["rule"]) != record["rule"]:
        rule = make_rule(args.rule or "cusum", args.threshold,
                         **_rule_settings(args, args.rule or "cusum"))
    elif args.threshold is not None or _rule_settings(args, record["rule"]):
        settings = {**calibrated_rule(record).describe(), **_rule_settings(args, record["rule"])}
        if args.threshold is not None:
            settings["threshold"] = args.threshold
        rule = make_rule(settings.pop("rule"), **settings)
    detector = StreamingDetector(args.model, args.window_s, rule)
    from diag.online.which_rotor import checked_log, which_rotor

    used = detector.calibration if rule is None else None
    fs = detector.features.sample_rate
    log = checked_log(args.file, fs, args.rpm_log, args.rotors, args.blades)  # before streaming
    trace = watch_trace(detector, args.file, args.hop_s)
    where = which_rotor(args.file, trace.alarm_s, fs, args.hop_s, log, args.blades)
    settings_line = describe_settings(detector.rule, used)
    plot = None
    if args.plots:
        plot = plot_trace(trace, Path(args.plots) / "watch.png",
                          f"{detector.loaded.name} ({Path(args.model).name}) on "
                          f"{Path(args.file).name}", detector.threshold,
                          detector.rule.describe()["rule"])
    if args.json:
        print(json.dumps({"path": args.file, "alarm_s": trace.alarm_s,
                          **detector.rule.describe(), "calibrated": used is not None,
                          "window_s": detector.window_s, "every_n_hops": detector.every_n_hops,
                          **where, **({"plot": str(plot)} if plot else {})}))
        return 0
    if trace.alarm_s is None:
        print(f"no alarm: {args.file} sounds healthy throughout ({settings_line})")
    else:
        print(f"alarm at {trace.alarm_s:.2f} s: {args.file} ({settings_line}); {where['where']}")
    if plot:
        print(f"wrote {plot}")
    return 0


def _import_args(p) -> None:
    p.add_argument("sources", nargs="+", metavar="SRC", help="audio files or folders")
    p.add_argument("--out", required=True, metavar="DATASET", help="dataset folder to write")
    how = p.add_mutually_exclusive_group()
    how.add_argument("--label", choices=("healthy", "faulty"), help="one label for every file")
    how.add_argument("--labels", metavar="CSV", help="CSV of path,label (paths relative to it)")
    how.add_argument("--layout", choices=("kaist",), help="labels from KAIST file names")
    p.add_argument("--clip-seconds", type=float, default=6.0, help="clip length (default 6)")
    p.add_argument("--overlap", type=float, default=0.0,
                   help="fraction shared by neighbouring clips (default 0)")
    p.add_argument("--include-motor-faults", action="store_true",
                   help="keep KAIST motor faults (condition motor_fault)")
    p.add_argument("--airframe", help="airframe column (default: each source folder's name)")


def _import(args) -> int:
    from diag.recordings.importer import Settings, import_recordings
    from propsim.io.drops import drops_line

    settings = Settings(args.clip_seconds, args.overlap, args.label, args.labels, args.layout,
                        args.include_motor_faults, args.airframe)
    result = import_recordings(args.sources, args.out, settings)
    total = result.files_used + len(result.skipped)
    if result.reused:
        print(f"{result.out} already holds this import ({len(result.rows)} clips from "
              f"{result.files_used} files); nothing written (remove it to import again)")
    else:
        print(f"wrote {result.out / 'manifest.csv'}: {len(result.rows)} clips from "
              f"{result.files_used} of {total} files")
    drops = drops_line(result.skipped, total, "files", f"{result.out / 'dataset.yaml'}")
    if drops:
        print(drops)
    return 0


def _distract_args(p) -> None:
    p.add_argument("--data", required=True, metavar="DIR", help="dataset folder")
    p.add_argument("--out", required=True, metavar="DIR", help="dataset folder to write")
    p.add_argument("--per-clip", type=int, default=4, help="copies per clip (default 4)")
    p.add_argument("--seed", type=int, default=0, help="seed of the sounds added (default 0)")
    _noise_args(p, "add real noise instead of synthetic sounds", "synthetic sounds")


def _noise_args(p, what: str, default: str) -> None:
    p.add_argument("--noise", metavar="DIR|BANK", default=None,
                   help=f"{what}: a folder of your own, or esc50-train, soundscape, real "
                        f"(../shared/realdata), or synthetic (default: {default})")
    p.add_argument("--noise-snr", metavar="LO,HI", default="-5,20",
                   help="clip-to-noise ratio range, dB (default -5,20)")


def _say_noise(metrics: dict) -> None:
    if "noise_used" in metrics:
        print(f"noise mixed into a copy of every training clip: {metrics['noise_used']}")


def _noise_settings(args) -> dict:
    """The training config's noise keys from --noise and --noise-snr (the bank is checked when
    training starts, and a bad folder is refused before any clip is read)."""
    if args.noise is None:
        return {}
    from propsim.datasets.noise_bank import parse_snr_range

    return {"noise": args.noise, "noise_snr_db": parse_snr_range(args.noise_snr)}


def _distract(args) -> int:
    from diag.recordings.distract import distract_dataset

    noise = None
    if args.noise is not None:
        from propsim.datasets.noise_bank import noise_mix

        noise = noise_mix(args.noise, args.noise_snr)
        print(f"noise: {noise.bank.describe()}")
    made = distract_dataset(args.data, args.out, _positive(args.per_clip, "per-clip"), args.seed,
                            noise=noise)
    print(f"wrote {args.out}/manifest.csv: {len(made)} clips with a sound that is not the drone "
          f"added (labels kept)")
    return 0


def _rpm_args(p) -> None:
    p.add_argument("file", metavar="FILE", help="audio file")
    p.add_argument("--blades", type=int, required=True, metavar="B", help="blades per propeller")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--fmin", type=float, default=60.0,
                   help="lowest blade-pass frequency searched, Hz (default 60)")
    p.add_argument("--fmax", type=float, default=2500.0,
                   help="highest blade-pass frequency searched, Hz (default 2500)")


def _rpm(args) -> int:
    from diag.core.long_files import is_long
    from propsim.io.audio import read_audio
    from propsim.listening.heard import rotor_heard
    from propsim.listening.rpm import track_rpm
    from propsim.listening.rpm_file import track_rpm_file

    _positive(args.blades, "blades")
    if not 0 < args.fmin < args.fmax:
        raise UserError(f"need 0 < --fmin < --fmax, got {args.fmin} and {args.fmax}")
    if is_long(args.file):  # read in blocks: memory stays flat whatever the length
        track = track_rpm_file(args.file, args.blades, fmin=args.fmin, fmax=args.fmax)
    else:
        samples, rate = read_audio(args.file)
        if len(samples) < rate // 10:
            raise UserError(f"{args.file}: {len(samples) / rate:.3f} s of audio; the rpm needs "
                            f"0.1 s")
        heard = rotor_heard(samples, rate)
        if not heard.heard:
            raise UserError(f"{args.file}: no rotor heard, so no rpm: {heard.reason}")
        track = track_rpm(samples, rate, args.blades, fmin=args.fmin, fmax=args.fmax)
    if args.json:
        print(json.dumps({"file": str(args.file), **track.to_dict()}))
    else:
        print(f"{track.median_rpm:.0f} rpm (blade pass {track.median_bpf_hz:.1f} Hz, "
              f"{args.blades} blades; {len(track.rpm)} frames from {track.rpm.min():.0f} to "
              f"{track.rpm.max():.0f} rpm)  {args.file}")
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


COMMANDS: dict[str, Command] = {
    "run": Command("the whole job of an experiment: generate, pretrain, fine-tune, evaluate, "
                   "report", _run_args, _run),
    "pretrain": Command("train a model on one or many dataset folders", _pretrain_args, _pretrain),
    "finetune": Command("adapt a model to a new airframe: K clips per class, or every clip",
                        _finetune_args, _finetune),
    "evaluate": Command("score a model on a dataset folder", _evaluate_args, _evaluate),
    "predict": Command("judge audio files", _predict_args, _predict),
    "export": Command("write a model as ONNX (fp32 or int8) for ONNX Runtime on the drone",
                      _export_args, _export),
    "latency": Command("how soon the streaming detector hears a propeller break, and how often "
                       "it cries wolf", _latency_args, _latency),
    "watch": Command("when the streaming detector would raise the alarm on a recording",
                     _watch_args, _watch),
    "import": Command("turn recordings into a dataset folder (clips, labels, manifest)",
                      _import_args, _import),
    "inject": Command("faulty stand-ins: a broken rotor added to healthy clips at the rpm heard "
                      "in each", _inject_args, _inject),
    "distract": Command("copies of clips with voices, birds, engines or wind added, labels "
                        "kept", _distract_args, _distract),
    "rpm": Command("hear the shaft rpm and blade-pass frequency of a recording", _rpm_args, _rpm),
    "stream-windows": Command("render windows of the target's twin as the streaming detector "
                              "hears them (thrust ramps, a break inside the window), and "
                              "optionally fine-tune a model on them", _stream_windows_args,
                              _stream_windows),
}


def build_parser() -> OneLineParser:
    parser = OneLineParser(prog="diag", description="Tell a damaged propeller from flight noise.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=OneLineParser)
    for name, command in COMMANDS.items():
        command.add_arguments(sub.add_parser(name, help=command.help, description=command.help))
    return parser


def main(argv=None) -> int:
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exc:  # --help (0) and usage errors (2): argparse already printed
        return int(exc.code or 0)
    try:
        return run_reporting_errors("diag", lambda: COMMANDS[args.command].run(args),
                                    "nothing was written")
    except BrokenPipeError:  # `diag ... | head`: the reader left; not an error of ours
        sys.stdout = open(os.devnull, "w")
        return 0


def _positive(value: int, name: str) -> int:
    if value < 1:
        raise UserError(f"{name}: must be at least 1, got {value}")
    return value


if __name__ == "__main__":
    sys.exit(main())
