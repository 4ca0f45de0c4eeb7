"""``diag watch``'s answer to "which rotor?": from an ESC rpm log when there is one, else the
shaft rate heard in the audio and an honest "rotor unknown".

The shaft rate heard is ``diag rpm``'s, one rule for both: the same track of the whole file
(``track_rpm_file``, at the file's own rate, the search centred on the whole recording's mean
spectrum), read at the frame that ends at the alarm. Watch once took the one second before the
alarm alone, resampled, and let that one frame pick its own tone: an alarm early in a clip left
a fraction of a second, whose own spectrum often picked a harmonic (a Mambo heard at 18,500 rpm
by ``diag rpm`` came out at 63,048)."""

from __future__ import annotations

import numpy as np

from diag.online.rpm_log import read_rpm_log, rotor_from_log
from propsim.io.audio import load_audio, read_audio
from propsim.io.audio_blocks import (
    LONG_S,
    file_info,
    resampled_excerpt,
    resampled_length,
)
from propsim.io.errors import UserError
from propsim.listening.heard import rotor_heard
from propsim.listening.rpm_file import FRAME_S, track_rpm_file

HEARD_S = FRAME_S  # the frame of diag rpm's track that ends at the alarm gives the shaft rate


def checked_log(path, fs: int, rpm_log=None, rotors=None, blades: int = 2):
    """The rpm log read against the recording's length (None without one): call it before
    streaming, so a bad log fails at once. ``rotors`` only means something with a log."""
    if blades < 1:
        raise UserError(f"--blades: must be at least 1, got {blades}")
    if rpm_log is None:
        if rotors is not None:
            raise UserError(f"--rotors: only checks the rotor columns of an --rpm-log; without "
                            f"one it means nothing (got --rotors {rotors})")
        return None
    rate, frames = file_info(path)  # the length from the header: a long file is never held
    return read_rpm_log(rpm_log, resampled_length(frames, rate, fs) / fs, rotors)


def heard_before(path, fs: int, first: int, last: int) -> np.ndarray:
    """Samples ``[first, last)`` at ``fs``; a long file is read around them only."""
    rate, frames = file_info(path)
    if frames <= LONG_S * rate:
        return load_audio(path, fs)[first:last]
    return resampled_excerpt(path, fs, first, last)


def which_rotor(path, alarm_s, fs: int, hop_s: float, log=None, blades: int = 2) -> dict:
    """JSON-ready: ``rotor`` (index or None), ``rotor_speed_rise`` (fraction), ``shaft_rpm``
    and a sentence ``where``; ``log`` from ``checked_log``."""
    if alarm_s is None:
        return {"rotor": None, "rotor_speed_rise": None, "shaft_rpm": None, "where": ""}
    if log is None:
        shaft_rpm, why = heard_shaft_rpm(path, alarm_s, blades)
        where = (f"shaft rate heard {shaft_rpm:.0f} rpm (as diag rpm hears it, {blades} "
                 f"blades)" if shaft_rpm is not None else f"no shaft rate heard: {why}")
        return {"rotor": None, "rotor_speed_rise": None, "shaft_rpm": shaft_rpm,
                "where": f"{where}; which rotor is unknown without --rpm-log"}
    return rotor_from_log(log, alarm_s, hop_s)  # the one reading of a log, as diag watch's


def heard_shaft_rpm(path, alarm_s: float, blades: int) -> tuple[float | None, str]:
    """``diag rpm``'s shaft rate at the alarm: its track of the whole file (same function, same
    search range), at the last frame that ends by the alarm (the first frame before that);
    None and the reason where ``diag rpm`` would refuse the file."""
    rate, frames = file_info(path)
    if frames <= LONG_S * rate:  # as diag rpm: a short file must hold a rotor's tone
        samples, rate = read_audio(path)
        if len(samples) >= rate // 10:
            heard = rotor_heard(samples, rate)
            if not heard.heard:
                return None, f"no rotor heard ({heard.reason})"
    try:
        track = track_rpm_file(path, blades)
    except UserError as exc:
        return None, str(exc)
    ends = track.times_s + min(HEARD_S, frames / rate) / 2
    index = max(0, int(np.searchsorted(ends, alarm_s + 1e-9, side="right")) - 1)
    return float(track.rpm[index]), ""
