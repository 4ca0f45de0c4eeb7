"""propsim command line: generate a dataset, render one clip, fit a twin to recordings.

Only argparse and the airframe names load before a command runs, so --help answers at once;
each command imports the simulator when it needs it."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from propsim.datasets.airframe import CONDITIONS, THRUST_LEVELS, load_airframe
from propsim.io.console import OneLineParser, run_reporting_errors
from propsim.io.errors import UserError
from propsim.physics.damage import DAMAGE_KINDS

DESCRIPTION = ("Synthesise multirotor noise from physics: labelled dataset folders, single clips, "
               "and synthetic twins of real drones.")


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="propsim", description=DESCRIPTION)
    commands = parser.add_subparsers(dest="command", required=True, parser_class=OneLineParser)

    about = "write a labelled dataset folder for one airframe, or for a fleet drawn from a family"
    gen = commands.add_parser("generate", help=about, description=about)
    gen.add_argument("airframe", help="airframe YAML file or built-in name such as quad_b; or a "
                     "family file (or the built-in 'fleet') to draw --airframes N airframes from")
    gen.add_argument("--out", required=True, help="dataset folder (resumed if it exists)")
    gen.add_argument("--clips-per-cell", type=_cell_counts, default=20,
                     help="clips per condition and thrust level (default 20), or per condition: "
                          "healthy=2,prop_a=1,prop_b=1 (also: "
                          f"{', '.join(DAMAGE_KINDS)})")
    gen.add_argument("--duration", type=float, default=6.0, help="clip length, s (default 6)")
    gen.add_argument("--seed", type=int, default=0, help="root seed (default 0)")
    gen.add_argument("--workers", type=int, default=1,
                     help="processes, or a local Ray's CPUs (default 1)")
    gen.add_argument("--executor", choices=("local", "ray"), default="local",
                     help="local processes (default) or Ray tasks (pip install \"propdiag[ray]\")")
    gen.add_argument("--address", metavar="ADDR",
                     help="with --executor ray: a running cluster (HOST:6379, or auto); "
                          "default: start a local Ray with --workers CPUs")
    gen.add_argument("--airframes", type=int, default=None,
                     help="family only: how many airframes to draw (default: the family's)")
    gen.add_argument("--noise", metavar="DIR|BANK", default=None,
                     help="mix noise into every clip, healthy and faulty alike: a folder of your "
                          "own noise, or esc50-train, esc50-test, soundscape, real (ESC-50 folds "
                          "1-3 and the soundscape of ../shared/realdata), synthetic")
    gen.add_argument("--noise-snr", metavar="LO,HI", default=None,
                     help="drone-to-noise ratio range, dB, drawn per clip (default -5,20)")

    about = "render one clip and its JSON recipe"
    one = commands.add_parser("render", help=about, description=about)
    one.add_argument("airframe", help="airframe YAML file, or a built-in name such as quad_b")
    one.add_argument("--condition", required=True,
                     help=f"one of {', '.join(CONDITIONS + DAMAGE_KINDS)}")
    one.add_argument("--thrust", required=True, help=f"one of {', '.join(THRUST_LEVELS)}")
    one.add_argument("--out", required=True, help="output WAV; the recipe goes beside it as .json")
    one.add_argument("--seed", type=int, default=0, help="seed of the clip's draws (default 0)")
    one.add_argument("--duration", type=float, default=6.0, help="clip length, s (default 6)")
    one.add_argument("--fault-onset", type=float, default=None,
                     help="time, s, at which the propeller breaks (default: broken throughout)")
    one.add_argument("--damaged-length-in", type=float, default=None,
                     help="tip-to-tip length of the broken propeller, inches (default: the "
                          "airframe's length for the condition)")

    about = "fit an airframe (a synthetic twin) to real healthy recordings of one drone"
    fit = commands.add_parser("fit", help=about, description=about)
    fit.add_argument("recordings", nargs="+", metavar="RECORDING", help="audio files or folders")
    fit.add_argument("--base", required=True, metavar="AIRFRAME.yaml",
                     help="airframe to start from: same blade count and rotor count")
    fit.add_argument("--out", required=True, metavar="TWIN.yaml", help="twin airframe to write")
    fit.add_argument("--name", help="the twin's name (default: BASE_twin)")
    fit.add_argument("--clips", type=int, default=6, help="twin clips per candidate (default 6)")
    return parser


def _cell_counts(text: str):
    """'20' or 'healthy=2,prop_a=1,prop_b=1'."""
    try:
        if "=" not in text:
            return int(text)
        return {k.strip(): int(v) for k, v in (part.split("=") for part in text.split(","))}
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a number or condition=number pairs, got {text!r}") from None


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    return run_reporting_errors("propsim", lambda: _COMMANDS[args.command](args),
                                "run the same command again to resume")


def _noise(args):
    """The noise mix of --noise and --noise-snr, or None."""
    from propsim.datasets.noise_bank import DEFAULT_SNR_DB, noise_mix

    if args.noise is None:
        if args.noise_snr is not None:
            raise UserError("noise-snr: needs --noise (which noise to mix)")
        return None
    mix = noise_mix(args.noise, DEFAULT_SNR_DB if args.noise_snr is None else args.noise_snr)
    snr = mix.snr_db
    print(f"noise: {mix.bank.describe()} at {snr[0]:g} to {snr[1]:g} dB SNR")
    return mix


def _generate(args) -> None:
    from contextlib import nullcontext

    from propsim.datasets.dataset import generate
    from propsim.datasets.executors import make_executor
    from propsim.datasets.family import check_airframe_count, is_family_file, load_family

    if args.airframes is not None:  # before a noise bank is read or a cluster started
        check_airframe_count(args.airframes)
    noise = _noise(args)
    executor = make_executor(args.executor, args.address, args.workers)
    with executor or nullcontext():  # connected before anything is written
        if args.airframes is not None or is_family_file(args.airframe):
            from propsim.datasets.fleet import generate_fleet

            if not isinstance(args.clips_per_cell, int):
                raise UserError("clips-per-cell: a family takes one number (healthy clips per "
                                "thrust level and airframe)")
            out = generate_fleet(load_family(args.airframe), args.out, args.airframes,
                                 args.clips_per_cell, args.duration, args.seed, args.workers,
                                 noise=noise, executor=executor)
        else:
            out = generate(load_airframe(args.airframe), args.out, args.clips_per_cell,
                           args.duration, args.seed, args.workers, noise=noise,
                           executor=executor)
    print(f"wrote {out / 'manifest.csv'}")


def _render(args) -> None:
    from propsim.datasets.dataset import render_clip
    from propsim.io.audio import write_wav
    from propsim.io.files import write_json

    frame = load_airframe(args.airframe)
    out = Path(args.out)
    if out.suffix.lower() != ".wav":
        raise UserError(f"{out}: --out must name a .wav file")
    if not out.parent.is_dir():
        raise UserError(f"{out.parent}: output folder does not exist")
    samples, sidecar = render_clip(frame, args.condition, args.thrust, args.seed, args.duration,
                                   args.fault_onset, args.damaged_length_in)
    try:
        write_wav(out, samples, frame.sample_rate)
        write_json(out.with_suffix(".json"), sidecar)
    except OSError as exc:
        raise UserError(f"{out}: cannot write: {exc.strerror or exc}") from None
    print(f"wrote {out} and {out.with_suffix('.json')}")


def _fit(args) -> None:
    from propsim.listening.fit import fit_twin, write_twin

    out = Path(args.out)
    if out.suffix.lower() not in (".yaml", ".yml"):
        raise UserError(f"{out}: --out must name a .yaml file")
    if not out.parent.is_dir():
        raise UserError(f"{out.parent}: output folder does not exist")
    if args.clips < 1:
        raise UserError(f"clips: must be at least 1, got {args.clips}")
    fit = fit_twin(args.recordings, load_airframe(args.base), args.clips, name=args.name)
    write_twin(fit, out)
    print(f"wrote {out}: {fit.summary()}")


_COMMANDS = {"generate": _generate, "render": _render, "fit": _fit}


if __name__ == "__main__":
    sys.exit(main())
