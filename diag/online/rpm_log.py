"""An ESC rpm log (``diag watch --rpm-log``): a CSV of time and one rpm column per rotor.

    time_s,rotor0,rotor1,rotor2,rotor3
    0.00,4410,4432,4398,4420
    0.05,4412,...

What Betaflight's bidirectional DShot or PX4's ``esc_status`` record, exported to CSV. The
first column is the time in seconds from the start of the audio; every other column is one
rotor's shaft rpm. The log is read onto the detector's hops (each hop's mean by linear
interpolation at its centre), after checks that name the file, the row and the reason.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from propsim.io.errors import UserError

MAX_GAP_S = 0.5  # longer than this between rows, and a break could slip by unlogged


def read_rpm_log(path: str | Path, audio_s: float, rotors: int | None = None) -> tuple:
    """(times_s, rpm (rows, rotors)) of a checked log that covers ``audio_s`` seconds."""
    path = Path(path)
    try:
        with path.open(newline="") as f:
            rows = list(csv.reader(f))
    except OSError as exc:
        raise UserError(f"{path}: cannot read the rpm log ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise UserError(f"{path}: not a text CSV file") from None
    if len(rows) < 3:
        raise UserError(f"{path}: an rpm log needs a header and at least two rows")
    header, body = rows[0], rows[1:]
    if len(header) < 3:
        raise UserError(f"{path}: need a time column and at least two rotor columns, got "
                        f"{len(header)} column(s)")
    if rotors is not None and len(header) - 1 != rotors:
        raise UserError(f"{path}: {len(header) - 1} rotor columns, but the drone has {rotors}")
    values = np.array([_row(path, i + 2, r, len(header)) for i, r in enumerate(body)])
    times, rpm = values[:, 0], values[:, 1:]
    step = np.diff(times)
    if (step <= 0).any():
        row = int(np.flatnonzero(step <= 0)[0]) + 3
        raise UserError(f"{path}: row {row}: time does not move forward "
                        f"({times[row - 3]:g} s, then {times[row - 2]:g} s)")
    if step.max() > MAX_GAP_S:
        row = int(np.argmax(step)) + 3
        raise UserError(f"{path}: row {row}: a gap of {step.max():.2f} s in the log (at most "
                        f"{MAX_GAP_S} s between rows)")
    if (rpm <= 0).any():
        raise UserError(f"{path}: row {int(np.flatnonzero((rpm <= 0).any(axis=1))[0]) + 2}: "
                        f"rpm must be greater than 0")
    if times[0] > MAX_GAP_S or times[-1] < audio_s - MAX_GAP_S:
        raise UserError(f"{path}: covers {times[0]:g} s to {times[-1]:g} s, but the audio lasts "
                        f"{audio_s:.2f} s")
    return times, rpm


def _row(path: Path, number: int, row: list, width: int) -> list:
    if len(row) != width:
        raise UserError(f"{path}: row {number}: {len(row)} values, the header has {width}")
    try:
        values = [float(v) for v in row]
    except ValueError:
        raise UserError(f"{path}: row {number}: not a number among {row}") from None
    if not np.isfinite(values).all():
        raise UserError(f"{path}: row {number}: NaN or infinite value")
    return values


def rpm_on_hops(times: np.ndarray, rpm: np.ndarray, hop_s: float, n_hops: int) -> np.ndarray:
    """The log at each hop's centre, (hops, rotors)."""
    centres = (np.arange(n_hops) + 0.5) * hop_s
    return np.stack([np.interp(centres, times, column) for column in rpm.T], axis=1)
