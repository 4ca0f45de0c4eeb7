"""``diag run``: the whole job of an experiment file."""

from __future__ import annotations


def _run_args(p) -> None:
    p.add_argument("experiment", nargs="?", metavar="EXPERIMENT",
                   help="experiment file, or a built-in by name: quickstart, paper, real_bebop, "
                        "transfer, enrol "
                        "(default: quickstart)")
    p.add_argument("--recordings", metavar="DIR",
                   help="real-recordings root for a kind: real or enrol experiment (default: "
                        "the file's root, or $PROPDIAG_REALDATA)")


def _run(args) -> int:
    from diag.experiments.common import report_headline
    from diag.experiments.enrol.config import is_enrol_experiment
    from diag.experiments.paper.run import run_experiment
    from diag.experiments.real.config import is_real_experiment
    from diag.experiments.transfer.config import is_transfer_experiment

    if is_transfer_experiment(args.experiment):
        from diag.experiments.transfer.run import run_transfer

        run_dir = run_transfer(args.experiment)
    elif is_enrol_experiment(args.experiment):
        from diag.experiments.enrol.run import run_enrol

        run_dir = run_enrol(args.experiment, args.recordings)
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
