"""One method scored on one held-out airframe's test set: the whole set and each of its slices
(``slices.py``), all from one pass of per-clip class probabilities, so the slices cost no more
inference and agree with the whole set clip for clip.

The whole set is scored by ``diag.core.evaluate.score``, as ``evaluate`` scores it, so the
accuracy of the learning curve is the one the benchmark always reported.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from diag.core.data import Dataset
from diag.core.evaluate import score
from diag.core.long_files import file_probabilities
from diag.core.model_file import load_model
from diag.experiments.transfer.slices import AUDIBLE, BURIED, SlicedTest


def network_probabilities(model_file: str | Path, test: Dataset) -> tuple[np.ndarray, list]:
    """Class probabilities per clip of ``test`` (clips, classes) and the model's classes."""
    loaded = load_model(model_file)
    probs, _ = file_probabilities(loaded, [c.path for c in test.clips])
    return probs.numpy(), list(loaded.classes)


def scored(probs: np.ndarray, classes, slices: SlicedTest) -> dict:
    """The whole test set's accuracy, balanced accuracy, ROC-AUC of P(faulty) and accuracy per
    condition; then the faults one could hear and the buried ones (each with every healthy
    clip), and each SNR band, in ``part`` form."""
    whole = score(probs, slices.test, classes)
    bands = [name for name in slices.masks if name not in (AUDIBLE, BURIED)]
    return {"accuracy": whole["accuracy"], "balanced_accuracy": whole["balanced_accuracy"],
            "roc_auc": whole["roc_auc"],
            "by_condition": {c: v["accuracy"] for c, v in whole.get("by_condition", {}).items()},
            AUDIBLE: part(probs, classes, slices, AUDIBLE),
            BURIED: part(probs, classes, slices, BURIED),
            "snr_bands": {name: part(probs, classes, slices, name) for name in bands}}


def part(probs: np.ndarray, classes, slices: SlicedTest, name: str) -> dict:
    """Clips, accuracy, balanced accuracy and ROC-AUC on one slice; None where a slice holds no
    clip (and ROC-AUC where it holds one class only)."""
    mask = np.array(slices.masks[name], dtype=bool)
    if not mask.any():
        return {"n": 0, "accuracy": None, "balanced_accuracy": None, "roc_auc": None}
    result = score(probs[mask], slices.part(name), classes)
    return {key: result[key] for key in ("n", "accuracy", "balanced_accuracy", "roc_auc")}
