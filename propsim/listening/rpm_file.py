"""The rpm of a recording of any length: short files whole, long ones in two passes of blocks.

``rpm.track_rpm`` keeps every frame's spectrum at once (half a megabyte a second of audio at
48 kHz, several copies deep), which a long flight cannot afford. A file longer than
``audio_blocks.LONG_S`` is read twice, a few frames at a time: the first pass sums the frames'
spectra into the recording's mean spectrum, which picks the tone; the second recomputes each
frame's spectrum and searches near that tone, as ``track_rpm`` does, with the same frames.
"""

from __future__ import annotations

import numpy as np
from tqdm import tqdm

from propsim.io import audio_blocks
from propsim.io.audio import read_audio
from propsim.io.audio_blocks import file_info, mono_blocks, scan_audio, spans
from propsim.io.console import progress_disabled
from propsim.io.errors import UserError
from propsim.listening.rpm import RpmTrack, bpf_of_frames, frame_power, track_rpm

FRAME_S, HOP_S = 1.0, 0.5  # track_rpm's defaults
BATCH = 32  # frames per spectrum batch: ~20 MB at 48 kHz


def track_rpm_file(path, blades: int, fmin: float = 60.0, fmax: float = 2500.0,
                   progress=None) -> RpmTrack:
    """``track_rpm`` of the file, whatever its length; refused under 0.1 s."""
    rate, frames = file_info(path)
    if frames <= audio_blocks.LONG_S * rate:
        samples, rate = read_audio(path)
        if len(samples) < rate // 10:
            raise UserError(f"{path}: {len(samples) / rate:.3f} s of audio; the rpm needs 0.1 s")
        return track_rpm(samples, rate, blades, fmin=fmin, fmax=fmax)
    info = scan_audio(path)
    frame, hop = int(FRAME_S * info.rate), max(1, int(HOP_S * info.rate))
    n = (info.frames - frame) // hop + 1

    def batches(desc):
        bar = tqdm(total=n, unit="frame", desc=desc, disable=progress_disabled(progress))
        rows = []
        for span in spans(mono_blocks(path, audio_blocks.BLOCK), frame, hop):
            if len(span) == frame:
                rows.append(span.astype(np.float64))
            if len(rows) == BATCH:
                yield frame_power(np.stack(rows), info.rate)
                bar.update(len(rows))
                rows = []
        if rows:
            yield frame_power(np.stack(rows), info.rate)
            bar.update(len(rows))
        bar.close()

    total = 0.0
    for power, _ in batches(f"rpm of {path}: mean spectrum"):
        total = total + power.sum(axis=0)
    bpf = np.concatenate([bpf_of_frames(power, total / n, freqs, info.rate, fmin, fmax)
                          for power, freqs in batches(f"rpm of {path}: frames")])
    starts = np.arange(len(bpf)) * hop
    return RpmTrack((starts + frame / 2) / info.rate, bpf, blades)
