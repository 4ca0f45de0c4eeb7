"""``diag watch``'s answer to "which rotor?": from an ESC rpm log when there is one, else the
shaft rate heard in the audio and an honest "rotor unknown"."""

from __future__ import annotations

import numpy as np

from diag.online.rpm_log import read_rpm_log, rotor_from_log
from propsim.io.audio import load_audio
from propsim.io.audio_blocks import (
    LONG_S,
    file_info,
    resampled_excerpt,
    resampled_length,
)
from propsim.io.errors import UserError
from propsim.listening.rpm import track_rpm

HEARD_S = 1.0  # audio before the alarm whose blade-pass frequency gives the shaft rate


def checked_log(path, fs: int, rpm_log=None, rotors=None, blades: int = 2):
    """The rpm log read against the recording's length (None without one): call it before
    streaming, so a bad log fails at once."""
    if blades < 1:
        raise UserError(f"--blades: must be at least 1, got {blades}")
    if rpm_log is None:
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
    end = int(round(alarm_s * fs))
    heard = heard_before(path, fs, max(0, end - int(HEARD_S * fs)), end)
    shaft_rpm = float(track_rpm(heard, fs, blades, frame_s=HEARD_S).rpm[-1])
    if log is None:
        return {"rotor": None, "rotor_speed_rise": None, "shaft_rpm": shaft_rpm,
                "where": f"shaft rate heard {shaft_rpm:.0f} rpm; which rotor is unknown "
                         f"without --rpm-log"}
    return rotor_from_log(log, alarm_s, hop_s)  # the one reading of a log, as diag watch's
