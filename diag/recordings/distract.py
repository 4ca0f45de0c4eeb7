"""Copies of a dataset's clips with a sound that is not the drone added
(``propsim.physics.distractor``).

Label, condition and evidence stay those of the clip the copy came from: a voice over a
healthy drone is still a healthy drone. Used by the real-recordings experiment so that the
other sounds of real recordings do not read as broken blades.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from tqdm import tqdm

from diag.core.data import Dataset, load_dataset
from diag.core.features import FeatureSettings
from propsim.datasets.noise_bank import NoiseMix, noisy_copy
from propsim.datasets.seeds import clip_seeds
from propsim.io.audio import load_audio, write_wav
from propsim.io.console import progress_disabled
from propsim.io.dataset_folder import new_dataset_folder, write_manifest
from propsim.physics.distractor import add, draw_distractor

SAMPLE_RATE = FeatureSettings().sample_rate


def distract_dataset(data: Dataset | str | Path, out: str | Path, per_clip: int = 1,
                     seed: int = 0, progress: bool | None = None,
                     noise: NoiseMix | None = None) -> Dataset:
    """Write ``per_clip`` distracted copies of every clip of ``data`` to ``out``; return them.

    With ``noise``, the sound added is a file of that bank at a drawn SNR (real noise for a
    user's fine-tuning clips) instead of a synthetic distractor."""
    data = data if isinstance(data, Dataset) else load_dataset(data)
    seeds = clip_seeds(seed, len(data) * per_clip)
    rows = []
    with new_dataset_folder(Path(out)) as staging:
        for i, clip in enumerate(tqdm(data.clips, desc="distract", unit="clip",
                                      disable=progress_disabled(progress))):
            samples = load_audio(clip.path, SAMPLE_RATE)
            for k in range(per_clip):
                n = i * per_clip + k
                rng, seconds = np.random.default_rng(seeds[n]), len(samples) / SAMPLE_RATE
                if noise is None:
                    drawn = draw_distractor(rng, seconds)
                    mixed = add(samples, SAMPLE_RATE, drawn)
                else:
                    mixed, drawn = noisy_copy(samples, noise, SAMPLE_RATE, rng)
                    drawn["kind"] = "noise_file"
                name = f"clips/{n:05d}_{drawn['kind']}_{clip.path.stem[:60]}.wav"
                write_wav(staging / name, mixed, SAMPLE_RATE)
                rows.append({"path": name, "label": clip.label,
                             "condition": clip.condition or clip.label,
                             "evidence": clip.evidence or "", "airframe": clip.airframe or "",
                             "duration_s": round(len(samples) / SAMPLE_RATE, 6),
                             "sample_rate": SAMPLE_RATE, "source_file": str(clip.path),
                             "distractor": json.dumps(drawn, separators=(",", ":"))})
        write_manifest(staging, rows, "distracted")
    return load_dataset(out)
