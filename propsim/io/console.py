"""The console: one-line errors for bad input, the error reporter, the progress switch.

Both command lines (``propsim`` and ``diag``) use these, so a user meets the same behaviour
everywhere: a usage error or bad input is one line on stderr with exit status 2, Ctrl-C is 130,
and progress bars show only on a terminal unless asked for.
"""

from __future__ import annotations

import argparse
import os
import sys

from propsim.io.errors import UserError


class OneLineParser(argparse.ArgumentParser):
    """argparse, but a usage error is one line on stderr (exit status 2), like every other error."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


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
