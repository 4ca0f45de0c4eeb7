"""``diag import``, ``diag inject`` and ``diag distract``: dataset folders made from
recordings."""

from __future__ import annotations

from diag.cli.common import _noise_args, _positive
from propsim.physics.damage import DAMAGE_KINDS, PAPER_FAULTS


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
    p.add_argument("--faults", nargs="+", default=list(PAPER_FAULTS),
                   choices=PAPER_FAULTS + DAMAGE_KINDS, metavar="KIND",
                   help=f"kinds of damage, taken in turn: any of "
                   f"{', '.join(PAPER_FAULTS + DAMAGE_KINDS)} (default: {' '.join(PAPER_FAULTS)}, "
                   "the paper's broken blades; the others at severities drawn from the "
                   "airframe's range)")


def _inject(args) -> int:
    from pathlib import Path

    import yaml

    from diag.recordings.inject import inject_dataset
    from propsim.datasets.airframe import load_airframe

    made = inject_dataset(args.data, load_airframe(args.airframe), args.out,
                          _positive(args.per_clip, "per-clip"), args.seed, args.faults,
                          min_signature_db=args.min_signature_db)
    drops = yaml.safe_load((Path(args.out) / "dataset.yaml").read_text())["drops"]
    print(f"wrote {args.out}/manifest.csv: {len(made)} injected faulty clips of "
          f"{drops['faults_drawn']} drawn (evidence: injected, not recorded breaks)")
    threshold = "" if args.min_signature_db is None else f" {args.min_signature_db:g}"
    left_out = {f"below --min-signature-db{threshold}": drops["faults_below_min_signature_db"],
                "on clips with no blade-pass tone heard": drops["faults_on_clips_skipped"]}
    if any(left_out.values()):
        reasons = ", ".join(f"{n} {why}" for why, n in left_out.items() if n)
        print(f"left out {drops['faults_drawn'] - len(made)} of {drops['faults_drawn']} faults: "
              f"{reasons} (each clip in {Path(args.out) / 'dataset.yaml'})")
    return 0


def _distract_args(p) -> None:
    p.add_argument("--data", required=True, metavar="DIR", help="dataset folder")
    p.add_argument("--out", required=True, metavar="DIR", help="dataset folder to write")
    p.add_argument("--per-clip", type=int, default=4, help="copies per clip (default 4)")
    p.add_argument("--seed", type=int, default=0, help="seed of the sounds added (default 0)")
    _noise_args(p, "add real noise instead of synthetic sounds", "synthetic sounds")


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
