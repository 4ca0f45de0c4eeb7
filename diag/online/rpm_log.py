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
from array import array
from pathlib import Path

import numpy as np

from diag.online.localise import speed_rise
from propsim.io.errors import UserError

MAX_GAP_S = 0.5  # longer than this between rows, and a break could slip by unlogged
# The log is streamed row by row into packed numbers (8 bytes a value), never held as text.
# 200 MB is an hour of eight rotors logged at 1 kHz; a longer one: log at a lower rate or split.
MAX_LOG_BYTES = 200_000_000
MAX_LINE = 4096  # characters in one row: a time and a few dozen rotors' rpm
# A rotor whose speed against the others rose less than this is not named: rotors trimmed and
# wandering a little either side of each other move this much with nothing broken, while a
# broken blade spins its rotor up 6% (9.6 in of a 10 in propeller) to 21% (8.6 in).
MIN_RISE = 0.01


def read_rpm_log(path: str | Path, audio_s: float, rotors: int | None = None) -> tuple:
    """(times_s, rpm (rows, rotors)) of a checked log that covers ``audio_s`` seconds. The
    file is read a row at a time; the first bad row is named."""
    path = Path(path)
    _check_file(path)
    try:
        with path.open(newline="", encoding="utf-8") as f:
            reader = csv.reader(_lines(f, path))
            times, rpm = _read_rows(path, reader, rotors)
    except OSError as exc:
        raise UserError(f"{path}: cannot read the rpm log ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise UserError(f"{path}: not a text CSV file") from None
    except csv.Error as exc:
        raise UserError(f"{path}: row {reader.line_num}: not CSV ({exc})") from None
    if times[0] > MAX_GAP_S or times[-1] < audio_s - MAX_GAP_S:
        raise UserError(f"{path}: covers {times[0]:g} s to {times[-1]:g} s, but the audio lasts "
                        f"{audio_s:.2f} s")
    return times, rpm


def _check_file(path: Path) -> None:
    try:
        if not path.is_file():
            raise UserError(f"{path}: cannot read the rpm log (" + (
                "not a regular file)" if path.exists() else "no such file)"))
        size = path.stat().st_size
    except OSError as exc:
        raise UserError(f"{path}: cannot read the rpm log ({exc.strerror})") from None
    if size > MAX_LOG_BYTES:
        raise UserError(f"{path}: {size / 1e6:.0f} MB, larger than the {MAX_LOG_BYTES / 1e6:.0f} "
                        f"MB an rpm log may be; log at a lower rate or split it")


def _lines(f, path: Path):
    """The file's lines, none longer than MAX_LINE (a file with no line ends is refused at the
    first MAX_LINE characters, not read whole)."""
    number = 0
    while True:
        line = f.readline(MAX_LINE + 1)
        if not line:
            return
        number += 1
        if len(line) > MAX_LINE:
            raise UserError(f"{path}: row {number}: longer than {MAX_LINE} characters; not an "
                            f"rpm log")
        yield line


def _read_rows(path: Path, reader, rotors: int | None) -> tuple:
    header = next(reader, None)
    if header is not None and len(header) < 3:
        raise UserError(f"{path}: need a time column and at least two rotor columns, got "
                        f"{len(header)} column(s)")
    if header is not None and rotors is not None and len(header) - 1 != rotors:
        raise UserError(f"{path}: {len(header) - 1} rotor columns, but the drone has {rotors}")
    times, rpm = array("d"), array("d")
    for row in reader:
        number = reader.line_num
        values = _row(path, number, row, len(header))
        if times and values[0] <= times[-1]:
            raise UserError(f"{path}: row {number}: time does not move forward "
                            f"({times[-1]:g} s, then {values[0]:g} s)")
        if times and values[0] - times[-1] > MAX_GAP_S:
            raise UserError(f"{path}: row {number}: a gap of {values[0] - times[-1]:.2f} s in "
                            f"the log (at most {MAX_GAP_S} s between rows)")
        if min(values[1:]) <= 0:
            raise UserError(f"{path}: row {number}: rpm must be greater than 0")
        times.append(values[0])
        rpm.extend(values[1:])
    if len(times) < 2:
        raise UserError(f"{path}: an rpm log needs a header and at least two rows")
    return (np.frombuffer(times, dtype=np.float64),
            np.frombuffer(rpm, dtype=np.float64).reshape(len(times), len(header) - 1))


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


def rotor_from_log(log: tuple, alarm_s: float | None, hop_s: float) -> dict:
    """What the log (``read_rpm_log``'s) says at the alarm, JSON-ready: ``rotor`` (the one that
    spun up against the others by at least MIN_RISE, else None), ``rotor_speed_rise`` (its
    rise, a fraction), ``shaft_rpm`` (its rpm, or the rotors' median when none is named) and a
    sentence ``where`` that says only what the log shows."""
    if alarm_s is None:
        return {"rotor": None, "rotor_speed_rise": None, "shaft_rpm": None, "where": ""}
    times, rpm = log
    n_hops = max(1, int(round(alarm_s / hop_s)))
    change = np.expm1(speed_rise(rpm_on_hops(times, rpm, hop_s, n_hops), n_hops - 1))
    at_alarm = np.array([np.interp(alarm_s, times, column) for column in rpm.T])
    up, down = int(np.argmax(change)), int(np.argmin(change))
    if change[up] >= MIN_RISE:
        return {"rotor": up, "rotor_speed_rise": float(change[up]),
                "shaft_rpm": float(at_alarm[up]),
                "where": f"rotor {up} (column {up + 1} of the log) spun up "
                         f"{change[up]:+.1%} against the others, {at_alarm[up]:.0f} rpm"}
    median = float(np.median(at_alarm))
    if change[down] <= -MIN_RISE:
        seen = (f"no rotor spun up against the others in the log; rotor {down} (column "
                f"{down + 1}) slowed {change[down]:+.1%}")
    else:
        seen = (f"no rotor's speed moved against the others in the log (all within "
                f"{MIN_RISE:.0%})")
    return {"rotor": None, "rotor_speed_rise": None, "shaft_rpm": median,
            "where": f"{seen}, so it does not say which rotor broke; rotors at a median "
                     f"{median:.0f} rpm"}
