"""What a user should know about a training set before trusting the model made from it.

Fine-tuning runs on whatever it is given; these are the cases in which its result says less than
it seems to: classes far apart in size, and nothing held out to choose the epoch on.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence

from diag.core.data import Dataset

UNBALANCED_RATIO = 4.0  # one class this many times the other's size


def training_cautions(train: Dataset, val: Dataset, classes: Sequence[str]) -> list[str]:
    """One line per caution, empty when there is nothing to say."""
    lines = []
    counts = Counter(clip.label if len(classes) == 2 else (clip.condition or clip.label)
                     for clip in train.clips)
    if len(counts) > 1:
        (big, n_big), (small, n_small) = counts.most_common()[0], counts.most_common()[-1]
        if n_big >= UNBALANCED_RATIO * n_small:
            lines.append(f"caution: unbalanced classes, {n_big} {big} against {n_small} {small} "
                         f"clips; the loss weighs the classes alike, so the {n_small} {small} "
                         f"clips are each weighed {n_big / n_small:.0f} times as much, and the "
                         f"model knows {small} from those few")
    if not val.clips:
        lines.append("caution: nothing held out for validation, so no epoch was chosen on "
                     "unseen clips: the model is the last epoch's")
    return lines
