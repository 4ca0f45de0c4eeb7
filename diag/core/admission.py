"""One admission of audio for every judgement, and the judging of files built on it, with no
torch: ``diag predict`` on a ``.pt`` (torch) and on an ``.onnx`` (ONNX Runtime) go through
these same functions, and a runtime only turns spectrograms into class probabilities.

A file is read (``read_audio``: a regular file, not empty, no NaN, a rate in range), its level
checked (``check_level``: not silent, not past +60 dBFS), its rate held against the model's
band (``check_rate``), its spectrogram made at the model's rate, and a model with a fixed
window refuses a shorter clip in seconds (``check_long_enough``); a clip with no rotor heard in
it (a DC file, once its mean is removed, is silence; toneless noise) gets no verdict but a
note. A file longer than ``audio_blocks.LONG_S`` is judged in blocks (``block_probabilities``:
memory bounded by the block; ``long_files`` says how the windows and the mean are kept), with
the file's level and rate checked whole first.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import NamedTuple

import numpy as np
from tqdm import tqdm

from diag.core.feature_settings import FeatureSettings, check_rate
from diag.core.verdict import p_faulty
from propsim.io import audio_blocks
from propsim.io.audio import check_level, check_rms_peak, read_audio, resample
from propsim.io.audio_blocks import file_info, resampled_blocks, scan_audio, spans
from propsim.io.console import progress_disabled
from propsim.io.errors import UserError
from propsim.listening.heard import rotor_heard


class Runtime(NamedTuple):
    """What a runtime brings to the judging of files: ``spectrogram(samples, settings)`` (its
    own, torch or numpy), ``clip_probabilities(specs)`` (clips, classes), the mean over each
    clip's windows, and ``input_probabilities(spec)`` (inputs, classes), one row per input the
    model judges in that spectrogram (a fixed window; or the whole of it)."""

    spectrogram: Callable
    clip_probabilities: Callable
    input_probabilities: Callable


def admitted_spectrogram(samples: np.ndarray, rate: int, settings: FeatureSettings, path,
                         spectrogram: Callable):
    """The spectrogram (``spectrogram``'s own kind) of audio read from ``path``, once its level
    and rate are ones a model can judge; errors name the file."""
    check_level(samples, path)
    check_rate(rate, settings, path)
    try:
        return spectrogram(resample(samples, rate, settings.sample_rate), settings)
    except UserError as exc:
        raise UserError(f"{path}: {exc}") from None


def check_long_enough(model, spec, path) -> None:
    """A model with a fixed window (paper_cnn) cannot judge a shorter clip: say so in seconds."""
    need = model.fixed_frames
    if need and spec.shape[-1] < need:
        s = model.features
        seconds = (s.n_fft + (need - 1) * s.hop) / s.sample_rate
        have = (s.n_fft + (spec.shape[-1] - 1) * s.hop) / s.sample_rate
        raise UserError(f"{path}: {have:.2f} s of audio, shorter than the {seconds:.2f} s window "
                        f"{model.name} judges")


def is_long(path) -> bool:
    """Longer than ``LONG_S``; a file that cannot be read is not long (its reader says why)."""
    try:
        rate, frames = file_info(path)
    except UserError:
        return False
    return frames > audio_blocks.LONG_S * rate


def predict_rows(model, files: Sequence, runtime: Runtime) -> list[dict]:
    """One row per file, in the order given, each judged on its own: ``{path, p_faulty,
    predicted, tone_db}``; for a file with no rotor in it (toneless noise) ``predicted`` is None
    and ``note`` says why; for one that cannot be judged (unreadable, silent, absurdly loud, too
    short, wrong rate) ``error`` holds the reason and the other files are judged all the same.
    A long file's row has the mean over its windows, and ``windows`` and ``max_p_faulty``."""
    rows, specs = [], []
    for f in files:
        if is_long(f):  # judged in blocks: memory stays flat whatever the length
            rows.append(_long_row(model, f, runtime))
            continue
        try:
            samples, rate = read_audio(f)
            spec = admitted_spectrogram(samples, rate, model.features, f, runtime.spectrogram)
            check_long_enough(model, spec, f)
        except UserError as exc:
            rows.append({"path": str(f), "error": str(exc)})
            continue
        heard = rotor_heard(samples, rate)
        row = {"path": str(f), "tone_db": round(heard.tone_db, 2)}
        if not heard.heard:  # toneless noise: no verdict, and say why
            rows.append({**row, "p_faulty": None, "predicted": None,
                         "note": f"no rotor heard: {heard.reason}"})
            continue
        rows.append(row)
        specs.append((row, spec))
    if specs:
        probs = runtime.clip_probabilities([s for _, s in specs])
        for (row, _), p in zip(specs, np.asarray(probs, dtype=np.float64)):
            row.update(_verdict(p, model.classes))
    return rows


def _verdict(p: np.ndarray, classes) -> dict:
    return {"p_faulty": round(float(p_faulty(p, classes)), 6),
            "predicted": classes[int(p.argmax())]}


def _long_row(model, path, runtime: Runtime) -> dict:
    try:
        p, extra = block_probabilities(model, path, runtime)
    except UserError as exc:
        return {"path": str(path), "error": str(exc)}
    return {"path": str(path), **_verdict(p, model.classes), **extra}


def block_probabilities(model, path, runtime: Runtime, progress=None) -> tuple[np.ndarray, dict]:
    """The mean class probabilities (float64) over the file's windows, judged block by block
    after the whole file's level and rate are checked, and ``{windows, max_p_faulty}``."""
    s = model.features
    info = scan_audio(path)
    check_rms_peak(info.rms, info.peak, path)
    check_rate(info.rate, s, path)
    length, step, least = block_shape(model.fixed_frames, s)
    total, count, top = np.zeros(len(model.classes)), 0, 0.0
    blocks = spans(resampled_blocks(path, info, s.sample_rate), length, step)
    n_blocks = max(1, -(-int(info.seconds * s.sample_rate) // step))
    for span in tqdm(blocks, total=n_blocks, unit="block", desc=f"judging {path}",
                     disable=progress_disabled(progress)):
        if s.frames(len(span)) < least:
            continue  # a tail shorter than one window, dropped as a clip's is
        p = np.asarray(runtime.input_probabilities(runtime.spectrogram(span, s)), np.float64)
        total += p.sum(axis=0)
        count += len(p)
        top = max(top, float(np.max(p_faulty(p, model.classes))))
    return total / count, {"windows": count, "max_p_faulty": round(top, 6)}


def block_shape(fixed_frames: int | None, s: FeatureSettings) -> tuple[int, int, int]:
    """Samples per block, samples between block starts, and the fewest frames judged."""
    block = audio_blocks.BLOCK
    if fixed_frames is None:  # propnet: a block is one clip
        return block, block, min(s.frames(block), s.frames_for_seconds(1.0))
    step = max(1, fixed_frames // 2)
    per_block = max(1, (s.frames(block) - fixed_frames) // step + 1)
    length = s.n_fft + ((per_block - 1) * step + fixed_frames - 1) * s.hop
    return length, per_block * step * s.hop, fixed_frames
