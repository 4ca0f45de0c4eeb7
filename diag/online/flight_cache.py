"""Rendered flights kept on disk by recipe, so a second replay of the same flights skips propsim.

A flight is a pure function of its recipe (``synth.render``), and the recipe holds the package
versions, so the SHA-256 of the recipe's canonical JSON names its samples safely: another
version, seed or setting gives another name. Files are written under a temporary name and
renamed, so parallel workers and an interrupted run never leave a half-written flight.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from pathlib import Path

import numpy as np

from propsim.io.errors import UserError
from propsim.physics.synth import render


def recipe_key(recipe: dict) -> str:
    return hashlib.sha256(json.dumps(recipe, sort_keys=True).encode()).hexdigest()


class FlightCache:
    """``cache(recipe)``: the rendered samples, from disk when this recipe was rendered before."""

    def __init__(self, folder: str | Path):
        self.folder = Path(folder)
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise UserError(f"{folder}: cannot use as the flight cache ({exc.strerror})") from None

    def path(self, recipe: dict) -> Path:
        return self.folder / f"{recipe_key(recipe)}.npy"

    def probabilities(self, recipe: dict, judge: str, compute) -> np.ndarray:
        """Per-hop P(faulty) of this flight by the detector named ``judge`` (a hash of the model
        and its window settings), from disk when stored, else ``compute()`` and stored."""
        path = self.folder / f"{recipe_key(recipe)}.{judge}.npy"
        if path.exists():
            try:
                return np.load(path, allow_pickle=False)
            except (OSError, ValueError):
                pass
        p = compute()
        self._store(path, p)
        return p

    def __call__(self, recipe: dict) -> np.ndarray:
        path = self.path(recipe)
        if path.exists():
            try:
                return np.load(path, allow_pickle=False)
            except (OSError, ValueError):
                pass  # unreadable (another tool's file, a full disk earlier): render it again
        samples = render(recipe)
        self._store(path, samples)
        return samples

    def _store(self, path: Path, array: np.ndarray) -> None:
        fd, tmp = tempfile.mkstemp(dir=self.folder, suffix=".tmp")
        try:
            with os.fdopen(fd, "wb") as f:
                np.save(f, array, allow_pickle=False)
            os.replace(tmp, path)
        except OSError:
            Path(tmp).unlink(missing_ok=True)  # a cache that cannot be written is no error


def judge_key(model, n_frames: int, every_n_hops: int, hop_samples: int,
              runtime: str = "torch") -> str:
    """Names one detector's per-hop probabilities: its weights, features, window and the
    runtime that judged them (their last digits differ between runtimes)."""
    h = hashlib.sha256()
    for name, tensor in sorted(model.model.state_dict().items()):
        h.update(name.encode())
        h.update(tensor.detach().cpu().contiguous().numpy().tobytes())
    h.update(json.dumps([model.name, model.features.to_dict(), list(model.classes), n_frames,
                         every_n_hops, hop_samples]).encode())
    if runtime != "torch":  # torch's names stay as they were, so their caches still count
        h.update(runtime.encode())
    return h.hexdigest()[:24]
