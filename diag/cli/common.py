"""Argument helpers that several command groups of ``diag`` share: one definition each.

Names start with an underscore: they belong to the ``diag.cli`` package, not to its users.
"""

from __future__ import annotations

import sys

from propsim.io.errors import UserError


def _positive(value: int, name: str) -> int:
    if value < 1:
        raise UserError(f"{name}: must be at least 1, got {value}")
    return value


def _noise_args(p, what: str, default: str) -> None:
    p.add_argument("--noise", metavar="DIR|BANK", default=None,
                   help=f"{what}: a folder of your own, or esc50-train, soundscape, real "
                        f"(../shared/realdata), or synthetic (default: {default})")
    p.add_argument("--noise-snr", metavar="LO,HI", default="-5,20",
                   help="clip-to-noise ratio range, dB (default -5,20)")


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
