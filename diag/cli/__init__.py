"""`diag` command line: each subcommand is a small function registered in ``COMMANDS``.

The commands live in one module per group: ``enrolment`` (enroll), ``learning`` (pretrain,
finetune), ``judging``
(evaluate, predict, rpm), ``online`` (latency, watch, stream-windows), ``recordings`` (import,
inject, distract), ``experiments`` (run) and ``export`` (export); argument helpers that
several groups share are in ``common``. To add one, write ``_x_args(parser)`` and
``_x(args) -> int`` in its group's module and add a row to ``COMMANDS``; ``main`` does parsing,
errors and exit codes for all of them. Bad input is one line on stderr, ``diag: error: ...``,
and exit status 2; ``--json`` prints exactly one JSON value on stdout. Each command imports
what it runs only when it runs, so ``diag --help`` answers at once.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable
from typing import NamedTuple

from diag.cli.enrolment import _enroll, _enroll_args
from diag.cli.experiments import _run, _run_args
from diag.cli.export import _export, _export_args
from diag.cli.judging import _evaluate, _evaluate_args, _predict, _predict_args, _rpm, _rpm_args
from diag.cli.learning import _finetune, _finetune_args, _pretrain, _pretrain_args
from diag.cli.online import (
    _latency,
    _latency_args,
    _stream_windows,
    _stream_windows_args,
    _watch,
    _watch_args,
)
from diag.cli.recordings import (
    _distract,
    _distract_args,
    _import,
    _import_args,
    _inject,
    _inject_args,
)
from propsim.io.console import OneLineParser, run_reporting_errors


class Command(NamedTuple):
    help: str
    add_arguments: Callable
    run: Callable


COMMANDS: dict[str, Command] = {
    "run": Command("the whole job of an experiment: generate, pretrain, fine-tune, evaluate, "
                   "report", _run_args, _run),
    "enroll": Command("your drone's own detector from a few minutes of its healthy flights, "
                      "judged against its own sound", _enroll_args, _enroll),
    "pretrain": Command("train a model on one or many dataset folders", _pretrain_args, _pretrain),
    "finetune": Command("adapt a model to a new airframe: K clips per class, or every clip",
                        _finetune_args, _finetune),
    "evaluate": Command("score a model on a dataset folder", _evaluate_args, _evaluate),
    "predict": Command("judge audio files", _predict_args, _predict),
    "export": Command("write a model as ONNX (fp32 or int8) for ONNX Runtime on the drone",
                      _export_args, _export),
    "latency": Command("how soon the streaming detector hears a propeller break, and how often "
                       "it cries wolf, on twin flights or on flights of the drone's own "
                       "held-out recordings", _latency_args, _latency),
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
