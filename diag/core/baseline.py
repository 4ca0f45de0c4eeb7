"""The classical baseline: shaft-order and sideband levels from the spectrum, logistic regression.

What a vibration engineer would try first. Hear the blade-pass frequency
(``propsim.listening.rpm``), divide it by the blade count to get the shaft rate f1, and read the log
power of the spectrum on a grid of shaft orders (0.5x to just past the fourth blade-pass harmonic,
in quarter orders), relative to the blade-pass tone. Expressed in orders, the features mean the same
on any airframe, so a model fitted on one fleet applies to another; scikit-learn does the rest.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy import signal
from sklearn.linear_model import LogisticRegression
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from diag.core.data import Dataset, targets
from propsim.io.audio import load_audio
from propsim.listening.rpm import estimate_bpf

ORDER_STEP = 0.25
SAMPLE_RATE = 16000


def order_grid(blades: int) -> np.ndarray:
    return np.arange(0.5, 4 * blades + 1.0 + 1e-9, ORDER_STEP)


def order_features(samples: np.ndarray, fs: int, blades: int) -> np.ndarray:
    """Log power at each shaft order of ``order_grid``, in dB relative to the blade-pass tone."""
    bpf = estimate_bpf(samples, fs)
    shaft = bpf / blades
    freqs, power = signal.welch(samples, fs, nperseg=min(len(samples), 8192))
    cumulative = np.concatenate([[0.0], np.cumsum(power)])

    def band_db(orders):
        lo = np.minimum(np.searchsorted(freqs, (orders - ORDER_STEP / 2) * shaft), len(freqs) - 1)
        hi = np.clip(np.searchsorted(freqs, (orders + ORDER_STEP / 2) * shaft), lo + 1, len(freqs))
        return 10 * np.log10((cumulative[hi] - cumulative[lo]) / (hi - lo) + 1e-20)

    return band_db(order_grid(blades)) - band_db(np.array([float(blades)]))


def off_blade_order_db(samples: np.ndarray, fs: int, blades: int) -> float:
    """The loudest whole shaft order from 1 to 2 x ``blades`` that is not a blade-pass
    harmonic, in dB against the blade-pass tone: how unbalanced a rotor sounds."""
    levels, grid = order_features(samples, fs, blades), order_grid(blades)
    off = [i for i, o in enumerate(grid)
           if float(o).is_integer() and int(o) % blades and 1 <= o <= 2 * blades]
    return float(levels[off].max())


def dataset_features(dataset: Dataset, blades: int | Sequence[int]) -> np.ndarray:
    """Order features of every clip; ``blades`` is one count for all or one per clip."""
    counts = [blades] * len(dataset) if np.isscalar(blades) else list(blades)
    width = len(order_grid(max(counts)))
    rows = []
    for clip, b in zip(dataset.clips, counts):
        row = order_features(load_audio(clip.path, SAMPLE_RATE), SAMPLE_RATE, b)
        rows.append(np.pad(row, (0, width - len(row)), constant_values=row.min()))
    return np.array(rows)


class OrderBaseline:
    """Standardised order features into an L2-regularised logistic regression."""

    def __init__(self, classes: Sequence[str] = ("healthy", "faulty"), c: float = 1.0):
        self.classes = tuple(classes)
        self.model = make_pipeline(StandardScaler(),
                                   LogisticRegression(C=c, max_iter=2000, class_weight="balanced"))

    def fit(self, features: np.ndarray, labels: np.ndarray) -> OrderBaseline:
        self.model.fit(features, labels)
        return self

    def probabilities(self, features: np.ndarray) -> np.ndarray:
        """Per clip, the probability of each class (columns in ``classes`` order)."""
        probs = np.zeros((len(features), len(self.classes)))
        probs[:, self.model.classes_] = self.model.predict_proba(features)
        return probs


def fit_baseline(dataset: Dataset, features: np.ndarray,
                 classes: Sequence[str] = ("healthy", "faulty")) -> OrderBaseline:
    return OrderBaseline(classes).fit(features, targets(dataset, classes))
