"""``diag evaluate``, ``diag predict`` and ``diag rpm``: what a model, or the ear, makes of
recordings."""

from __future__ import annotations

import json
import sys

from diag.cli.common import _model_or_shipped, _positive
from propsim.io.errors import UserError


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
