"""Real noise in fine-tuning: copies of every training clip with noise mixed in at a drawn SNR.

A user's few clips of their own drone were all recorded on one day in one place; a detector
tuned on them alone reads the first gust, engine or bird as a change. So each training clip
also trains as ``copies`` mixes with files of a noise bank (``propsim.datasets.noise_bank``:
ESC-50's training folds, the soundscape, or any folder of the user's), healthy and faulty alike.

Only the training side gets copies: validation and test clips stay as recorded, and a copy
never sits on the other side of a split from its clip. The copies live in the feature cache
under a name of their own (``CLIP#noiseK``), so the training loop treats them as clips. Each
mix is drawn from the config's seed and the clip's place, and the model file records the
bank, the SNR range and the copies, so a tuned model says what it heard.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from diag.core.data import Dataset
from diag.core.features import samples_spectrogram
from propsim.datasets.noise_bank import NoiseMix, noisy_copy
from propsim.datasets.seeds import clip_seeds
from propsim.io.audio import read_audio, resample
from propsim.io.console import progress_disabled

SEED_OFFSET = 7919  # keeps the mixes' draws apart from the training seed's other streams


def with_noise_copies(train: Dataset, cache, mix: NoiseMix, copies: int, seed: int) -> Dataset:
    """``train`` plus ``copies`` noise mixes of each of its clips, their spectrograms put in
    ``cache`` (a ``train.FeatureCache``). Reading, mixing and the spectrograms take minutes
    for a few hundred clips on two cores, so they have a bar like the cache's own (on a
    terminal, as ``cache.progress`` asks; PROPDIAG_QUIET=1 silences it)."""
    seeds = clip_seeds(seed + SEED_OFFSET, len(train) * copies)
    extra = []
    bar = tqdm(train.clips, desc="noise copies", unit="clip",
               disable=progress_disabled(getattr(cache, "progress", None)))
    for i, clip in enumerate(bar):
        samples, rate = read_audio(clip.path)
        samples = resample(samples, rate, cache.settings.sample_rate)
        for k in range(copies):
            rng = np.random.default_rng(seeds[i * copies + k])
            mixed, _ = noisy_copy(samples, mix, cache.settings.sample_rate, rng)
            copy = replace(clip, path=Path(f"{clip.path}#noise{k}"))
            cache.put(copy.path, samples_spectrogram(mixed.astype(np.float32),
                                                     cache.settings.sample_rate, cache.settings,
                                                     clip.path))
            extra.append(copy)
    return train.subset(train.clips + tuple(extra))
