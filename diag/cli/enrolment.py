"""``diag enroll``: a drone's healthy recordings become its own detector."""

from __future__ import annotations

import json
from pathlib import Path

from propsim.io.errors import UserError


def _enroll_args(p) -> None:
    p.add_argument("recordings", nargs="+", metavar="RECORDING",
                   help="audio files or folders of them: the drone flying healthy (any length, "
                        "rate or channels; a minute of two or more flights is recommended, 10 s "
                        "at least)")
    p.add_argument("--out", required=True, metavar="MODEL.pt",
                   help="the drone's detector to write (its report beside it: "
                        "MODEL.enrolment.md and .png)")
    p.add_argument("--false-alarms", default="1%", metavar="RATE",
                   help="share of held-out healthy windows allowed above the threshold, as 1%% "
                        "or 0.01 (default 1%%)")
    p.add_argument("--model", default=None, metavar="MODEL.pt",
                   help="the propnet or streamnet whose embedding judges (default: the "
                        "shipped fleet model)")
    p.add_argument("--blades", type=int, default=2,
                   help="blades per propeller, for the faulty stand-ins (default 2)")
    p.add_argument("--base", default=None, metavar="AIRFRAME",
                   help="airframe whose damaged propellers the stand-ins copy (default: quad_b for "
                        "2 blades, quad_9in_3blade for 3)")
    p.add_argument("--noise", default="real", metavar="DIR|BANK",
                   help="noise mixed into a copy of every window: a folder of your own, or "
                        "esc50-train, soundscape, real (../shared/realdata), or synthetic "
                        "(default real; synthetic when the shared data is absent)")
    p.add_argument("--noise-snr", default="5,20", metavar="LO,HI",
                   help="drone-to-noise ratio range of those copies, dB (default 5,20)")
    p.add_argument("--seed", type=int, default=0,
                   help="seed of the noise copies and the stand-ins (default 0)")
    p.add_argument("--force", action="store_true",
                   help="replace an existing --out file that is not a model file")
    p.add_argument("--json", action="store_true", help="print one JSON object of the figures")


def _enroll(args) -> int:
    from diag.core.model_file import check_model_output, load_model
    from diag.core.shipped_model import shipped_model_path
    from diag.enrolment.enrol import EnrolConfig, enrol
    from propsim.datasets.noise_bank import parse_snr_range
    from propsim.io.lock import exclusive_lock

    out = check_model_output(args.out, args.recordings, args.force)
    config = EnrolConfig(false_alarm_rate=_rate(args.false_alarms), noise=args.noise,
                         noise_snr_db=parse_snr_range(args.noise_snr), base=args.base,
                         blades=args.blades, seed=args.seed)
    trunk = load_model(args.model or shipped_model_path())
    with exclusive_lock(out.parent, f"{out.parent} (enrolling {out.name})"):
        summary = enrol(args.recordings, out, trunk, config)
    metrics = load_model(out).metrics
    if args.json:
        print(json.dumps({"model": str(out), "report": summary["report"], **metrics}))
        return 0
    print(summary_line(out, summary, metrics))
    return 0


def summary_line(out: Path, summary: dict, metrics: dict) -> str:
    caught = metrics["stand_ins_detected"]
    stand_ins = "no stand-in could be made" if caught is None else \
        f"faulty stand-ins detected {100 * caught:.0f}%"
    caution = f"\ncaution: {summary['caution']}" if summary["caution"] else ""
    return (f"wrote {out}: enrolled on {metrics['enrolled_s']:.1f} s of healthy flight "
            f"({len(summary['recordings'])} recording(s), {summary['flights']} flight(s), "
            f"{summary['windows']} windows); at "
            f"the threshold for {100 * metrics['asked_false_alarm_rate']:g}% false alarms, "
            f"held-out healthy windows {100 * metrics['held_out_false_alarms']:.1f}% faulty, "
            f"with noise {100 * metrics['held_out_noisy_false_alarms']:.1f}%, {stand_ins}; "
            f"report {summary['report']}{caution}")


def _rate(text: str) -> float:
    """'1%' or '0.01'."""
    try:
        value = float(text[:-1]) / 100 if text.endswith("%") else float(text)
    except ValueError:
        raise UserError(f"false-alarms: a rate such as 1% or 0.01, got {text!r}") from None
    return value
