"""Judging files of any length: short ones whole, exactly as ever; long ones in blocks.

A file up to ``LONG_S`` is one clip: one spectrogram, normalised as a whole, and the mean of
the class probabilities over its windows (``models.clip_probabilities``). A longer file is read
block by block at the model's rate. Each block holds a whole number of the model's windows, on
the same grid of half-overlapping windows the whole file would have, and is normalised on its
own (as the streaming detector normalises each window); propnet, which judges a clip whole,
judges each block of ``audio_blocks.BLOCK`` samples. The file's figure is still the mean over
its windows, so a long file and a clip mean the same thing, and the mean is what ``predict``
reports: a few noisy windows of a long healthy flight must not flag it, as a max over
thousands of windows would. Where in the file a break starts is ``diag watch``'s job;
``predict`` adds the window count and the largest window's P(faulty) for a long file.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from tqdm import tqdm

from diag.core.features import check_rate, clip_spectrogram, spectrogram
from diag.core.model_file import LoadedModel, p_faulty
from diag.core.models import clip_probabilities, clip_windows
from propsim.io import audio_blocks
from propsim.io.audio import check_rms_peak
from propsim.io.audio_blocks import file_info, resampled_blocks, scan_audio, spans
from propsim.io.console import progress_disabled
from propsim.io.errors import UserError

BATCH = 64


def file_probabilities(loaded: LoadedModel, files: Sequence,
                       progress=None) -> tuple[torch.Tensor, dict]:
    """Class probabilities per file (files, classes), and for each long file's index its
    ``{windows, max_p_faulty}``."""
    long, extra = {}, {}
    for i, f in enumerate(files):
        if is_long(f):
            long[i], extra[i] = long_file_probabilities(loaded, f, progress)
    specs = [clip_spectrogram(f, loaded.features) for i, f in enumerate(files) if i not in long]
    short = clip_probabilities(loaded.model, specs) if specs else None
    return in_file_order(short, long, len(files), len(loaded.classes)), extra


def in_file_order(short, long: dict, n: int, n_classes: int) -> torch.Tensor:
    """(files, classes) probabilities: each long file's row at its index, the rows of the
    others (``short``, in their order) at the remaining indices."""
    probs = torch.zeros(n, n_classes)
    rest = [i for i in range(n) if i not in long]
    if rest:
        probs[rest] = short
    for i, p in long.items():
        probs[i] = p
    return probs


def is_long(path) -> bool:
    """Longer than ``LONG_S``; a file that cannot be read is not long (its reader says why)."""
    try:
        rate, frames = file_info(path)
    except UserError:
        return False
    return frames > audio_blocks.LONG_S * rate


@torch.no_grad()
def long_file_probabilities(loaded: LoadedModel, path, progress=None) -> tuple[torch.Tensor, dict]:
    """The mean class probabilities over the file's windows, judged block by block."""
    s, model = loaded.features, loaded.model.eval()
    info = scan_audio(path)
    check_rms_peak(info.rms, info.peak, path)
    check_rate(info.rate, s, path)
    length, step, least = _block_shape(model, s)
    total, count, top = torch.zeros(len(loaded.classes), dtype=torch.float64), 0, 0.0
    blocks = spans(resampled_blocks(path, info, s.sample_rate), length, step)
    n_blocks = max(1, -(-int(info.seconds * s.sample_rate) // step))
    for span in tqdm(blocks, total=n_blocks, unit="block", desc=f"judging {path}",
                     disable=progress_disabled(progress)):
        if s.frames(len(span)) < least:
            continue  # a tail shorter than one window, dropped as a clip's is
        windows = clip_windows(model, spectrogram(span, s))
        for start in range(0, len(windows), BATCH):
            p = model(windows[start:start + BATCH].float()).softmax(dim=1).double()
            total += p.sum(dim=0)
            count += len(p)
            top = max(top, float(np.max(p_faulty(p.numpy(), loaded.classes))))
    return (total / count).float(), {"windows": count, "max_p_faulty": round(top, 6)}


def _block_shape(model, s) -> tuple[int, int, int]:
    """Samples per block, samples between block starts, and the fewest frames judged."""
    size = model.fixed_frames
    block = audio_blocks.BLOCK
    if size is None:  # propnet: a block is one clip
        return block, block, min(s.frames(block), s.frames_for_seconds(1.0))
    step = max(1, size // 2)
    per_block = max(1, (s.frames(block) - size) // step + 1)
    length = s.n_fft + ((per_block - 1) * step + size - 1) * s.hop
    return length, per_block * step * s.hop, size
