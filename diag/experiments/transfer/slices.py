"""The parts of a held-out airframe's test set that the report scores apart from the whole:

- bands of the SNR each clip's test noise was mixed in at (the recipe's ``noise_mix.snr_db``),
  the configured ``target_data.test_snr_db`` cut into ``protocol.snr_bands`` equal parts;
- every healthy clip with the faults one could hear (``recipe_signature_db`` at least
  ``protocol.audible_db``), and every healthy clip with the rest, the faults buried in the
  drone's own sound.

A pooled figure can hide that a method works at 5 dB and guesses at -5 dB, or that it finds
the faults it could hear and none of the others.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from diag.core.data import Dataset, load_dataset
from propsim.io.dataset_folder import manifest_column
from propsim.io.errors import UserError
from propsim.listening.inject import recipe_signature_db

AUDIBLE, BURIED = "audible", "buried"


@dataclass(frozen=True)
class SnrBands:
    """Bands between ``edges``: each closed below and open above, the last closed at both ends,
    so every SNR of the range (its top included) lies in exactly one band."""
    edges: tuple[float, ...]

    @classmethod
    def even(cls, snr_range: tuple[float, float], count: int) -> SnrBands:
        """``snr_range`` cut into ``count`` bands of equal width."""
        lo, hi = snr_range
        if count < 1 or (count > 1 and not hi > lo):
            raise UserError(f"snr_bands: {count} bands of the range [{lo:g}, {hi:g}] dB: needs "
                            "at least one band, and a range wider than a point for more")
        return cls(tuple(float(e) for e in np.linspace(lo, hi, count + 1)))

    @property
    def labels(self) -> list[str]:
        last = len(self.edges) - 2
        return [f"[{lo:.3g}, {hi:.3g}{']' if i == last else ')'}"
                for i, (lo, hi) in enumerate(zip(self.edges, self.edges[1:]))]

    def band_of(self, snr_db: float) -> int:
        """The index of the band that holds ``snr_db``; outside the range a UserError (the
        test set was not mixed as the experiment says)."""
        if not self.edges[0] <= snr_db <= self.edges[-1]:
            raise UserError(f"SNR {snr_db:g} dB lies outside the test range "
                            f"[{self.edges[0]:g}, {self.edges[-1]:g}] dB")
        return int(np.searchsorted(self.edges[1:-1], snr_db, side="right"))


@dataclass(frozen=True)
class SlicedTest:
    """A test set and, per slice name, which of its clips (in its order) the slice holds."""
    test: Dataset
    snr_db: tuple[float, ...]  # per clip, the test noise's drawn SNR
    signature_db: tuple[float | None, ...]  # per clip; None for a healthy one
    masks: dict  # AUDIBLE, BURIED and each band's label -> tuple of bools

    def part(self, name: str) -> Dataset:
        return self.test.subset(c for c, kept in zip(self.test.clips, self.masks[name]) if kept)

    def faults_in(self, name: str) -> int:
        return sum(kept and c.label == "faulty"
                   for c, kept in zip(self.test.clips, self.masks[name]))


def clip_snr_db(recipe: dict, where: str = "") -> float:
    """The SNR a clip's noise step was mixed in at (``propsim.datasets.noise_bank``)."""
    step = recipe.get("noise_mix")
    if not isinstance(step, dict) or "snr_db" not in step:
        raise UserError(f"{where}: the clip's recipe has no noise step, so no drawn SNR to "
                        "band it by (was the test set made without test_noise?)")
    return float(step["snr_db"])


def slices_of(test: Dataset, recipes: dict, bands: SnrBands, min_signature_db: float,
              signature=recipe_signature_db) -> SlicedTest:
    """The slices of ``test`` from each clip's recipe (by clip path); ``signature`` measures a
    faulty clip's fault against the same clip without it."""
    snr = [clip_snr_db(recipes[c.path], str(c.path)) for c in test.clips]
    sig = [signature(recipes[c.path]) if c.label == "faulty" else None for c in test.clips]
    healthy = [s is None for s in sig]
    masks = {AUDIBLE: tuple(h or s >= min_signature_db for h, s in zip(healthy, sig)),
             BURIED: tuple(h or s < min_signature_db for h, s in zip(healthy, sig))}
    band = [bands.band_of(x) for x in snr]
    masks.update({label: tuple(b == i for b in band) for i, label in enumerate(bands.labels)})
    return SlicedTest(test, tuple(snr), tuple(sig), masks)


@lru_cache(maxsize=16)
def sliced_test_folder(folder: str, edges: tuple[float, ...],
                       min_signature_db: float) -> SlicedTest:
    """``slices_of`` a test folder, once per run: the signature renders every fault twice, and
    every seed scores the same test set."""
    test = load_dataset(folder)
    recipes = {path: json.loads(text)
               for path, text in manifest_column(Path(folder), "recipe").items()}
    return slices_of(test, recipes, SnrBands(edges), min_signature_db)
