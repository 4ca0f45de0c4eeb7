"""The ceiling of a held-out airframe: each method trained on that airframe's own pool, all of
it rather than K clips per class, and tested on the same test set: what the airframe's own data
allows, beside what the fleet and a few shots give.

The networks are trained from scratch, not from the fleet's pretraining, so the ceiling owes
nothing to propsim's fleet; for as many epochs as fine-tuning gets (sized for two CPU cores),
with no clip held out for validation (every pool clip trains; the last epoch is kept). The
baseline is fitted on the pool alone.
"""

from __future__ import annotations

from pathlib import Path

from diag.core.baseline import fit_baseline
from diag.core.data import CLASS_SETS, Dataset
from diag.core.train import TrainConfig, pretrain
from diag.experiments.transfer.scoring import network_probabilities, scored
from diag.experiments.transfer.slices import SlicedTest

CEILING = "ceiling"  # the name the ceiling's model files carry: <model>_<target>_ceiling.pt


def ceiling_scores(training, networks: dict, features, pool: Dataset, slices: SlicedTest,
                   target: str, seed: int, models: Path, progress=None) -> dict:
    """Per method, ``scoring.scored`` of it trained on ``pool`` alone: each network of
    ``networks`` (name -> its FeatureSettings overrides) saved as ``<model>_<target>_ceiling.pt``
    in ``models``, and the baseline (``features``: the run's shaft-order features)."""
    classes = CLASS_SETS["binary"]
    result = {}
    for model, overrides in networks.items():
        out = models / f"{model}_{target}_{CEILING}.pt"
        pretrain([pool], out, TrainConfig(
            model=model, epochs=training.finetune_epochs, seed=seed, window_s=training.window_s,
            batch_size=training.batch_size, progress=progress, features=overrides),
                 val=pool.subset([]))
        result[model] = scored(*network_probabilities(out, slices.test), slices)
    baseline = fit_baseline(pool, features(pool), classes)
    result["baseline"] = scored(baseline.probabilities(features(slices.test)), classes, slices)
    return result
