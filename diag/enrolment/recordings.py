"""The healthy recordings a drone is enrolled on: found, read, checked and cut into windows.

A recording is any audio file soundfile reads, at any rate and channel count (mixed down and
resampled to the detector's rate). It is cut into windows of the streaming detector's length;
a window in which no rotor is heard (silence between flights, the drone on the ground, a
toneless gust) is left out and counted, since it says nothing about how the drone sounds.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from diag.online.detect import DEFAULT_HOP_S
from diag.recordings.importer import audio_files, find_files
from propsim.io.audio import read_audio, resample
from propsim.io.console import progress_disabled
from propsim.io.errors import UserError
from propsim.listening.heard import rotor_heard
from propsim.listening.rpm import estimate_bpf

WINDOW_S = 1.0  # the streaming detector's window (diag/online/detect.py)
# Windows step by the streaming detector's hop, so each recording's held-out scores are the
# stream diag watch would judge on it (alarm.py sets the alarm from them).
HOP_S = DEFAULT_HOP_S
MIN_WINDOW_S = 0.5  # a clip shorter than WINDOW_S but this long is one window of its own
MIN_AUDIO_S = 10.0  # fewer heard seconds than this give no usable spread of healthy sound
RECOMMENDED_S = 60.0
MAX_FILE_S = 1800.0  # held whole in memory (115 MB at 16 kHz); longer flights: split the file
# A drone's blade-pass tone moves with thrust by about 0.75x to 1.3x of hover (rpm.py's
# SEARCH_SPAN); recordings further apart than this are two drones or an octave misheard.
BPF_DISAGREEMENT = 1.8
BPF_SECONDS = 30.0  # the blade-pass tone is heard on the first this many seconds of a file
# A rotor unheard for this long within a file is the drone landed: the windows on either side
# are two flights (a gust or a toneless second leaves shorter gaps).
FLIGHT_GAP_S = 5.0


@dataclass(frozen=True)
class Recording:
    path: str
    samples: np.ndarray  # float32 at the detector's rate
    starts: tuple[int, ...]  # first sample of every window in which a rotor is heard
    window: int  # samples per window: WINDOW_S, or the whole of a shorter clip
    unheard_windows: int  # windows left out: no rotor heard
    bpf_hz: float  # the blade-pass tone heard, NaN when none

    def flights(self, rate: int) -> np.ndarray:
        """The flight (0, 1, ...) of each kept window: a new one after FLIGHT_GAP_S or more
        with no rotor heard."""
        gaps = np.diff(np.asarray(self.starts, dtype=np.int64)) > FLIGHT_GAP_S * rate
        return np.r_[0, np.cumsum(gaps)].astype(int) if self.starts else np.zeros(0, int)

    def heard_s(self, rate: int) -> float:
        """Seconds of audio the kept windows span (overlapping windows counted once)."""
        if not self.starts:
            return 0.0
        hop = min(int(HOP_S * rate), self.window)
        covered = len(self.starts) * hop + self.window - hop
        return min(covered, len(self.samples)) / rate


def find_audio_files(paths) -> list[Path]:
    """Every audio file named or under a named folder, each once, in a stable order (``diag
    import``'s own search); a folder holding none is refused."""
    for given in map(Path, paths):
        if given.is_dir() and not audio_files(given):
            raise UserError(f"{given}: folder holds no audio files")
    return [path for _, path in find_files([str(p) for p in paths])]


def read_recording(path: Path, rate: int) -> Recording:
    """One file read, mixed down, resampled and cut into its heard windows."""
    samples, file_rate = read_audio(path)
    if len(samples) > MAX_FILE_S * file_rate:
        raise UserError(f"{path}: {len(samples) / file_rate / 60:.0f} minutes; enrolment holds "
                        f"each file whole, so split files longer than {MAX_FILE_S / 60:.0f} "
                        f"minutes")
    samples = resample(samples, file_rate, rate).astype(np.float32)
    size = window_size(len(samples), rate)
    starts = range(0, len(samples) - size + 1, int(HOP_S * rate)) if size else range(0)
    heard = tuple(a for a in starts if rotor_heard(samples[a:a + size], rate).heard)
    bpf = _blade_pass_hz(samples, heard, size, rate)
    return Recording(str(path), samples, heard, size, len(starts) - len(heard), bpf)


def window_size(n_samples: int, rate: int) -> int:
    """WINDOW_S, or the whole of a shorter clip of at least MIN_WINDOW_S (datasets of short
    clips); 0 for a clip too short to judge."""
    size = int(WINDOW_S * rate)
    if n_samples >= size:
        return size
    return n_samples if n_samples >= MIN_WINDOW_S * rate else 0


def read_recordings(paths, rate: int, progress=None) -> list[Recording]:
    """The recordings, refused in one line when together they hold too little heard audio."""
    files = find_audio_files(paths)
    recordings = [read_recording(f, rate) for f in _each(files, progress)]
    check_enough(recordings, rate)
    return [r for r in recordings if r.starts]


def check_enough(recordings: list[Recording], rate: int) -> None:
    heard = sum(r.heard_s(rate) for r in recordings)
    if heard >= MIN_AUDIO_S:
        return
    total = sum(len(r.samples) for r in recordings) / rate
    names = ", ".join(Path(r.path).name for r in recordings[:3])
    more = f" and {len(recordings) - 3} more" if len(recordings) > 3 else ""
    raise UserError(f"enrolment: {heard:.1f} s with a rotor heard in {total:.1f} s of audio "
                    f"({len(recordings)} recording(s): {names}{more}); at least "
                    f"{MIN_AUDIO_S:g} s of the drone flying healthy are needed, "
                    f"{RECOMMENDED_S:g} s recommended")


def bpf_disagreement(recordings: list[Recording]) -> str | None:
    """One line when the recordings' blade-pass tones are too far apart to be one drone."""
    heard = sorted((r for r in recordings if np.isfinite(r.bpf_hz)), key=lambda r: r.bpf_hz)
    if len(heard) < 2:
        return None
    # A tenth of the recordings at either end may be misheard; two drones are more than that.
    cut = len(heard) // 10
    low, high = heard[cut], heard[len(heard) - 1 - cut]
    if high.bpf_hz <= BPF_DISAGREEMENT * low.bpf_hz:
        return None
    return (f"the recordings disagree on the blade-pass tone: {low.bpf_hz:.0f} Hz in "
            f"{Path(low.path).name}, {high.bpf_hz:.0f} Hz in {Path(high.path).name}; two "
            f"drones (or blade counts) in one enrolment, or one tone misheard by an octave. "
            f"Enrol one drone at a time")


def _blade_pass_hz(samples: np.ndarray, starts: tuple, size: int, rate: int) -> float:
    """The blade-pass tone of the heard windows: up to BPF_SECONDS of them that do not
    overlap, joined."""
    keep, end = [], -1
    for a in starts:
        if a >= end and len(keep) * size < BPF_SECONDS * rate:
            keep.append(a)
            end = a + size
    if not keep:
        return float("nan")
    joined = np.concatenate([samples[a:a + size] for a in keep])
    return float(estimate_bpf(joined.astype(np.float64), rate))


def _each(files: list[Path], progress):
    from tqdm import tqdm

    return tqdm(files, desc="read recordings", unit="file", disable=progress_disabled(progress))
