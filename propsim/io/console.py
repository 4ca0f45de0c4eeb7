"""The console: one-line errors for bad input, the error reporter, the progress switch.

Both command lines (``propsim`` and ``diag``) use these, so a user meets the same behaviour
everywhere: a usage error or bad input is one line on stderr with exit status 2, Ctrl-C is 130,
and progress bars show only on a terminal unless asked for.
"""

from __future__ import annotations

import argparse
import errno
import math
import os
import sys

from propsim.io.errors import UserError


class OneLineParser(argparse.ArgumentParser):
    """argparse, but a usage error is one line on stderr (exit status 2), like every other error."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")

    def parse_known_args(self, args=None, namespace=None):
        parsed, rest = super().parse_known_args(args, namespace)
        # Every number on a command line is finite: NaN passes every `<` check unnoticed.
        for name, value in vars(parsed).items():
            if isinstance(value, float) and not math.isfinite(value):
                self.error(f"--{name.replace('_', '-')}: must be a finite number, got {value}")
        return parsed, rest


def run_reporting_errors(prog: str, command, interrupted: str) -> int:
    """Run ``command()``: bad input becomes one line on stderr and exit status 2, Ctrl-C 130."""
    try:
        return command() or 0
    except UserError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{prog}: interrupted; {interrupted}", file=sys.stderr)
        return 130
    except MemoryError:
        print(f"{prog}: error: out of memory; ask for less at once", file=sys.stderr)
        return 2
    except OSError as exc:
        # A full disk, a read-only folder: the system's reason is the user's to act on.
        print(f"{prog}: error: {os_error_line(exc)}", file=sys.stderr)
        return 2


def os_error_line(exc: OSError) -> str:
    """One line for a failed system call: the file it named and the reason."""
    where = f"{exc.filename}: " if exc.filename else ""
    reason = exc.strerror or str(exc) or type(exc).__name__
    if exc.errno == errno.ENOSPC:
        reason += "; free some disk and run the same command again"
    return f"{where}{reason}".splitlines()[0]


def progress_disabled(progress: bool | None) -> bool | None:
    """tqdm's ``disable``: bars only on a terminal unless asked; PROPDIAG_QUIET=1 silences them."""
    if os.environ.get("PROPDIAG_QUIET"):
        return True
    return not progress if progress is not None else None  # tqdm: None means off a TTY


def options_lacking_help(parser: argparse.ArgumentParser) -> list[str]:
    """What a command line's --help leaves unexplained: a subcommand without a description, an
    option without help, an optional default the help does not state, raw backticks."""
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    bad = []
    for name, command in sub.choices.items():
        if not command.description or "`" in command.description:
            bad.append(f"{name}: no description, or raw backticks in it")
        for action in command._actions:
            if isinstance(action, argparse._HelpAction):
                continue
            label = f"{name} {'/'.join(action.option_strings) or action.dest}"
            text = action.help or ""
            if not text or "`" in text:
                bad.append(f"{label}: no help, or raw backticks in it")
            elif (action.default is not None and action.default is not False
                  and not action.required
                  and "default" not in text):
                bad.append(f"{label}: its default {action.default!r} is not in its help")
    return bad
