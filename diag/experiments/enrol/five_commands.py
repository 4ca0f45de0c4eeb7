"""The five-command path of today, as a baseline of the enrolment benchmark: what a user did
before ``diag enroll`` existed (docs/real_recordings.md, "The commands, in short"), run in
process on one drone's healthy enrolment audio alone, by the functions the real experiment's
``real`` model is made with (``diag.experiments.common``):

1. ``diag import --label healthy --clip-seconds 1``: the enrolment files cut into 1 s clips;
2. ``propsim fit``: a twin airframe fitted to those clips, from the airframe of the drone's
   blade count that ``diag enroll``'s stand-ins copy (``diag.enrolment.stand_ins``);
3. ``diag inject --min-signature-db 0``: the twin's broken blades (prop_a, prop_b) added to
   every clip at the rpm heard, ``diag inject``'s default 2 per clip, those nobody could hear
   left out (the user has no faulty recording);
4. ``diag distract``: ``diag distract``'s default 4 copies of every clip and one of every
   fault with other sounds added: files of the bank ``diag enroll``'s noise copies hear
   (``--noise real``) when the shared data is there, else the synthetic distractors;
5. ``diag finetune``: the shipped fleet propnet (the benchmark's trunk) fine-tuned on all of
   it, as the real experiment tunes (whole model, head kept, no validation split: every one
   of ``five_commands_epochs`` epochs runs).

No twin clips (``propsim generate`` of the twin): the README's old path gave ``diag finetune``
the recordings, the injected faults and the distracted copies only, which is the real
experiment's ``real`` model, not its ``full`` one. A clip's score is the log-odds of the
classifier's P(faulty), the mean over the clip's 1 s windows as ``diag predict`` judges it,
so 0 is its own threshold (P = 0.5), set without test data.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import torch

from diag.core.features import spectrogram
from diag.core.model_file import LoadedModel, load_model
from diag.core.models import clip_probabilities
from diag.core.train import finetune_all
from diag.enrolment.stand_ins import base_airframe
from diag.experiments.common import (
    distractor_noise,
    fitted_twin,
    imported,
    user_training_sets,
    user_tune_config,
)

CLIP_S = 1.0  # diag import --clip-seconds
INJECTED_PER_CLIP = 2  # diag inject --per-clip (its default)
MIN_SIGNATURE_DB = 0.0  # diag inject --min-signature-db, as the README's path ran it
DISTRACTED_PER_CLIP = 4  # diag distract --per-clip (its default)
WINDOW_S = 1.0  # diag finetune's training crop
PROBABILITY_FLOOR = 1e-30  # log-odds stay finite where a probability underflows


def five_command_scorer(paths: list[Path], blades: int, trunk: LoadedModel, noise: str,
                        seed: int, epochs: int):
    """The classifier the five commands make from the enrolment files ``paths`` of a drone
    with ``blades`` blades per propeller (``trunk``: the model ``diag finetune`` starts from;
    ``noise``: the bank of diag enroll's noise copies), as a function from clips to
    log-odds of "faulty"."""
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        train = imported(paths, work / "real_train", CLIP_S)
        twin = fitted_twin([c.path for c in train.clips], base_airframe(blades),
                           work / "twin.yaml", seed, "enrolled_drone_twin")
        # files of diag enroll's bank at distract's SNRs; without it, distract's own distractors
        heard = distractor_noise("" if noise == "synthetic" else noise)
        parts = user_training_sets(train, twin, work, seed, INJECTED_PER_CLIP, MIN_SIGNATURE_DB,
                                   DISTRACTED_PER_CLIP, heard)
        out = work / "five_commands.pt"
        finetune_all(trunk.path, parts, out, user_tune_config(seed, epochs, WINDOW_S, False))
        model = load_model(out)

    healthy = model.classes.index("healthy")

    def score(clips) -> np.ndarray:
        with torch.inference_mode():
            specs = [spectrogram(np.asarray(x, np.float32), model.features) for x in clips]
            probs = clip_probabilities(model.model, specs).double().numpy()
        faulty = np.delete(probs, healthy, axis=1).sum(1)  # every class but healthy
        return (np.log(np.maximum(faulty, PROBABILITY_FLOOR))
                - np.log(np.maximum(probs[:, healthy], PROBABILITY_FLOOR)))
    return score

