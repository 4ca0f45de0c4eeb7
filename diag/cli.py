"""`diag` command line: each subcommand is a small function registered in ``COMMANDS``.

To add one (``run``, ``latency``, ...), write ``_x_args(parser)`` and ``_x(args) -> int`` and
add a row to ``COMMANDS``; ``main`` does parsing, errors and exit codes for all of them.
Bad input is one line on stderr, ``diag: error: ...``, and exit status 2; ``--json`` prints
exactly one JSON value on stdout.
"""

from __future__ import annotations

import json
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
    p.add_argument("--model", default="propnet", choices=("propnet", "paper_cnn"))
    p.add_argument("--epochs", type=int, default=40, help="most epochs (default 40)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--classes", default="binary", choices=("binary", "three"))
    _force_arg(p)


def _force_arg(p) -> None:
    p.add_argument("--force", action="store_true",
                   help="replace an existing --out file that is not a model file")


def _pretrain(args) -> int:
    from diag.core.model_file import check_model_output
    from diag.core.train import TrainConfig, pretrain

    check_model_output(args.out, args.data, args.force)
    cfg = TrainConfig(model=args.model, epochs=_positive(args.epochs, "epochs"), seed=args.seed,
                      classes=args.classes)
    result = pretrain(args.data, args.out, cfg)
    m = result["metrics"]
    print(f"wrote {args.out}: {args.model}, {m['n_train']} training clips, best epoch "
          f"{m['best_epoch']}, validation accuracy {m.get('val_accuracy', float('nan')):.4f}")
    return 0


def _finetune_args(p) -> None:
    p.add_argument("--model", required=True, metavar="MODEL.pt", help="pretrained model file")
    p.add_argument("--data", nargs="+", required=True, metavar="DIR",
                   help="dataset folder(s) of the new airframe: real clips, injected faults "
                        "(diag inject), twin clips (propsim generate)")
    p.add_argument("--shots", type=int, default=None, metavar="K",
                   help="clips per class; the rest are scored (default: train on every clip, "
                        "20%% of each folder and class held out for validation)")
    p.add_argument("--out", required=True, metavar="MODEL.pt", help="model file to write")
    p.add_argument("--head-only", action="store_true", help="train the new head alone")
    p.add_argument("--epochs", type=int, default=None, help="epochs (default 20)")
    p.add_argument("--seed", type=int, default=0)
    _force_arg(p)


def _finetune(args) -> int:
    from diag.core.data import load_datasets
    from diag.core.model_file import check_model_output
    from diag.core.train import finetune, finetune_all, finetune_config

    check_model_output(args.out, [args.model, *args.data], args.force)
    extra = {} if args.epochs is None else {"epochs": _positive(args.epochs, "epochs")}
    cfg = finetune_config(head_only=args.head_only, seed=args.seed, **extra)
    if args.shots is None:
        result = finetune_all(args.model, args.data, args.out, cfg)
        m = result["metrics"]
        held = (f" ({m['n_val']} more held out for validation, accuracy "
                f"{m['val_accuracy']:.4f})" if m["n_val"] else "")
        print(f"wrote {args.out}: fine-tuned on {m['n_train']} clips{held}; evidence, all "
              f"{m['n_train'] + m['n_val']}: {_evidence_line(result['train'], result['val'])}")
        return 0
    result = finetune(args.model, load_datasets(args.data), _positive(args.shots, "shots"),
                      args.out, cfg)
    test = result["metrics"].get("test")
    tail = f"; accuracy on the other {test['n']} clips {test['accuracy']:.4f}" if test else ""
    print(f"wrote {args.out}: fine-tuned on {args.shots} clips per class{tail}")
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
    p.add_argument("--per-clip", type=int, default=2, help="faulty clips per healthy clip (2)")
    p.add_argument("--min-signature-db", type=float, default=None, metavar="DB",
                   help="leave out faults quieter than this against the clip's noise (0 is a "
                        "3 dB rise at the broken rotor's shaft orders; default: keep all)")
    p.add_argument("--seed", type=int, default=0)


def _inject(args) -> int:
    from diag.recordings.inject import inject_dataset
    from propsim.airframe import load_airframe

    made = inject_dataset(args.data, load_airframe(args.airframe), args.out,
                          _positive(args.per_clip, "per-clip"), args.seed,
                          min_signature_db=args.min_signature_db)
    print(f"wrote {args.out}/manifest.csv: {len(made)} injected faulty clips "
          f"(evidence: injected, not recorded breaks)")
    return 0


def _evaluate_args(p) -> None:
    p.add_argument("--model", required=True, metavar="MODEL.pt")
    p.add_argument("--data", required=True, metavar="DIR")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plots", metavar="DIR", help="write confusion.png into DIR")


def _evaluate(args) -> int:
    from diag.core.evaluate import evaluate, format_table

    result = evaluate(args.model, args.data, plots=args.plots)
    print(json.dumps(result) if args.json else format_table(result))
    return 0


def _predict_args(p) -> None:
    p.add_argument("--model", required=True, metavar="MODEL.pt")
    p.add_argument("files", nargs="+", metavar="FILE", help="audio files")
    p.add_argument("--json", action="store_true", help="print one JSON list")


def _predict(args) -> int:
    from diag.core.evaluate import predict

    rows = predict(args.model, args.files)
    if args.json:
        print(json.dumps(rows))
    else:
        for row in rows:
            print(f"{row['predicted']:<8} p_faulty {row['p_faulty']:.4f}  {row['path']}")
    return 0


def _run_args(p) -> None:
    p.add_argument("experiment", nargs="?", metavar="EXPERIMENT",
                   help="experiment file, or a built-in by name: quickstart, paper, real_bebop "
                        "(default: quickstart)")
    p.add_argument("--recordings", metavar="DIR",
                   help="real-recordings root for a kind: real experiment (default: the "
                        "file's recordings.root, or $PROPDIAG_REALDATA)")


def _run(args) -> int:
    from diag.experiments.paper.run import run_experiment
    from diag.experiments.real.config import is_real_experiment

    if is_real_experiment(args.experiment):
        from diag.experiments.real.run import run_real

        run_dir = run_real(args.experiment, args.recordings)
        if run_dir is None:
            return 0  # skipped, and said why
    else:
        run_dir = run_experiment(args.experiment)
    print(f"wrote {run_dir / 'report.md'} and {run_dir / 'metrics.json'}")
    return 0


def _rule_args(p) -> None:
    p.add_argument("--rule", default="cusum", choices=("cusum", "k_of_n"),
                   help="decision rule (default cusum on the log-odds)")
    p.add_argument("--drift", type=float, default=None, help="cusum: log-odds drift (default 0)")
    p.add_argument("--k", type=int, default=None, help="k_of_n: high hops needed (default 3)")
    p.add_argument("--n", type=int, default=None, help="k_of_n: out of the last n (default 5)")
    p.add_argument("--window-s", type=float, default=None,
                   help="seconds of audio the model judges (default: the model's own)")


def _rule_settings(args) -> dict:
    names = ("drift",) if args.rule == "cusum" else ("k", "n")
    return {n: getattr(args, n) for n in names if getattr(args, n) is not None}


def _latency_args(p) -> None:
    p.add_argument("--model", required=True, metavar="MODEL.pt")
    p.add_argument("--airframe", nargs="+", required=True, metavar="AIRFRAME.yaml",
                   help="airframe file(s) the flights draw from")
    p.add_argument("--episodes", type=int, required=True, metavar="N", help="reported flights")
    p.add_argument("--calibration-episodes", type=int, default=None, metavar="N",
                   help="flights (other seeds) that choose the threshold (default: as --episodes)")
    p.add_argument("--seed", type=int, default=0, help="root seed: flights use seed, seed+1, ...")
    p.add_argument("--flight-s", type=float, default=30.0, help="flight length (default 30)")
    p.add_argument("--every-n-hops", type=int, default=1, help="run the model every n-th hop")
    _rule_args(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plots", metavar="DIR", help="write operating_curve.png into DIR")


def _latency(args) -> int:
    from diag.online.latency import measure_latency

    result = measure_latency(args.model, args.airframe, args.episodes, seed=args.seed,
                             flight_s=args.flight_s, rule=args.rule,
                             rule_settings=_rule_settings(args),
                             calibration_episodes=args.calibration_episodes,
                             window_s=args.window_s, every_n_hops=args.every_n_hops,
                             plots=args.plots)
    print(json.dumps(result) if args.json else _latency_table(result))
    return 0


def _latency_table(r: dict) -> str:
    def cell(value, fmt):
        return "n/a" if value is None else fmt.format(value)

    rows = [("median delay, s", "median_delay_s", "{:.2f}"),
            ("p95 delay, s", "p95_delay_s", "{:.2f}"),
            ("max delay, s", "max_delay_s", "{:.2f}"), ("missed", "missed_rate", "{:.1%}"),
            ("false alarms / h", "false_alarms_per_hour", "{:.2f}"),
            ("  95% upper bound", "false_alarms_per_hour_upper95", "{:.2f}")]
    lines = [f"{r['episodes']} flights ({r['faulty_flights']} broke), {r['healthy_hours']:.2f} h "
             f"of healthy flight; {r['rule']} threshold {r['threshold']:.3g}",
             f"({r['calibration']['note']})", f"{'':<20}{'streaming':>12}{'6 s clips':>12}"]
    for name, key, fmt in rows:
        lines.append(f"{name:<20}{cell(r.get(key), fmt):>12}"
                     f"{cell(r['baseline'].get(key), fmt):>12}")
    if r.get("plot"):
        lines.append(f"wrote {r['plot']}")
    return "\n".join(lines)


def _watch_args(p) -> None:
    p.add_argument("--model", required=True, metavar="MODEL.pt")
    p.add_argument("file", metavar="FILE.wav", help="a recording of a flight")
    p.add_argument("--threshold", type=float, default=None,
                   help="the rule's threshold (default: the rule's; diag latency picks one)")
    p.add_argument("--hop-s", type=float, default=0.1, help="audio per update (default 0.1 s)")
    _rule_args(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")


def _watch(args) -> int:
    from diag.online.detect import StreamingDetector
    from diag.online.rules import make_rule

    rule = make_rule(args.rule, args.threshold, **_rule_settings(args))
    detector = StreamingDetector(args.model, args.window_s, rule)
    alarm_s = detector.run_file(args.file, args.hop_s)
    if args.json:
        print(json.dumps({"path": args.file, "alarm_s": alarm_s, **rule.describe()}))
    elif alarm_s is None:
        print(f"no alarm: {args.file} sounds healthy throughout ({args.rule}, threshold "
              f"{rule.threshold:g})")
    else:
        print(f"alarm at {alarm_s:.2f} s: {args.file} ({args.rule}, threshold {rule.threshold:g})")
    return 0


def _import_args(p) -> None:
    p.add_argument("sources", nargs="+", metavar="SRC", help="audio files or folders")
    p.add_argument("--out", required=True, metavar="DATASET", help="dataset folder to write")
    how = p.add_mutually_exclusive_group()
    how.add_argument("--label", choices=("healthy", "faulty"), help="one label for every file")
    how.add_argument("--labels", metavar="CSV", help="CSV of path,label (paths relative to it)")
    how.add_argument("--layout", choices=("kaist",), help="labels from KAIST file names")
    p.add_argument("--clip-seconds", type=float, default=6.0, help="clip length (default 6)")
    p.add_argument("--overlap", type=float, default=0.0, help="fraction shared by clips (0)")
    p.add_argument("--include-motor-faults", action="store_true",
                   help="keep KAIST motor faults (condition motor_fault)")
    p.add_argument("--airframe", help="airframe column (default: each source folder's name)")


def _import(args) -> int:
    from diag.recordings.importer import Settings, import_recordings

    settings = Settings(args.clip_seconds, args.overlap, args.label, args.labels, args.layout,
                        args.include_motor_faults, args.airframe)
    result = import_recordings(args.sources, args.out, settings)
    print(f"wrote {result.out / 'manifest.csv'}: {len(result.rows)} clips from "
          f"{result.files_used} files; {len(result.skipped)} files skipped")
    return 0


def _distract_args(p) -> None:
    p.add_argument("--data", required=True, metavar="DIR", help="dataset folder")
    p.add_argument("--out", required=True, metavar="DIR", help="dataset folder to write")
    p.add_argument("--per-clip", type=int, default=4, help="copies per clip (4)")
    p.add_argument("--seed", type=int, default=0)


def _distract(args) -> int:
    from diag.recordings.distract import distract_dataset

    made = distract_dataset(args.data, args.out, _positive(args.per_clip, "per-clip"), args.seed)
    print(f"wrote {args.out}/manifest.csv: {len(made)} clips with a sound that is not the drone "
          f"added (labels kept)")
    return 0


def _rpm_args(p) -> None:
    p.add_argument("file", metavar="FILE", help="audio file")
    p.add_argument("--blades", type=int, required=True, metavar="B", help="blades per propeller")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--fmin", type=float, default=60.0, help="lowest BPF searched, Hz (60)")
    p.add_argument("--fmax", type=float, default=2500.0, help="highest BPF searched, Hz (2500)")


def _rpm(args) -> int:
    from propsim.rpm_file import track_rpm_file

    _positive(args.blades, "blades")
    if not 0 < args.fmin < args.fmax:
        raise UserError(f"need 0 < --fmin < --fmax, got {args.fmin} and {args.fmax}")
    track = track_rpm_file(args.file, args.blades, fmin=args.fmin, fmax=args.fmax)
    if args.json:
        print(json.dumps({"file": str(args.file), **track.to_dict()}))
    else:
        print(f"{track.median_rpm:.0f} rpm (blade pass {track.median_bpf_hz:.1f} Hz, "
              f"{args.blades} blades; {len(track.rpm)} frames from {track.rpm.min():.0f} to "
              f"{track.rpm.max():.0f} rpm)  {args.file}")
    return 0


COMMANDS: dict[str, Command] = {
    "run": Command("the whole job of an experiment: generate, pretrain, fine-tune, evaluate, "
                   "report", _run_args, _run),
    "pretrain": Command("train a model on one or many dataset folders", _pretrain_args, _pretrain),
    "finetune": Command("adapt a model to a new airframe: K clips per class, or every clip",
                        _finetune_args, _finetune),
    "evaluate": Command("score a model on a dataset folder", _evaluate_args, _evaluate),
    "predict": Command("judge audio files", _predict_args, _predict),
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
