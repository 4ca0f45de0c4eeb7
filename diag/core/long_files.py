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

The block loop itself has no torch (``admission.block_probabilities``), so the ONNX Runtime
path reads long files in the same blocks; here it is given the torch model (``torch_runtime``).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from diag.core.admission import Runtime, block_probabilities, is_long
from diag.core.features import clip_spectrogram, spectrogram
from diag.core.model_file import LoadedModel
from diag.core.models import clip_probabilities, clip_windows

__all__ = ["file_probabilities", "in_file_order", "is_long", "long_file_probabilities",
           "torch_runtime"]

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


def long_file_probabilities(loaded: LoadedModel, path, progress=None) -> tuple[torch.Tensor, dict]:
    """The mean class probabilities over the file's windows, judged block by block."""
    mean, extra = block_probabilities(loaded, path, torch_runtime(loaded), progress)
    return torch.as_tensor(mean).float(), extra


def torch_runtime(loaded: LoadedModel) -> Runtime:
    """The torch model as ``admission`` judges files with it."""
    model = loaded.model.eval()

    @torch.no_grad()
    def input_probabilities(spec) -> torch.Tensor:
        windows = clip_windows(model, spec)
        return torch.cat([model(windows[a:a + BATCH].float()).softmax(dim=1).double()
                          for a in range(0, len(windows), BATCH)])

    return Runtime(spectrogram, lambda specs: clip_probabilities(model, specs).double(),
                   input_probabilities)
