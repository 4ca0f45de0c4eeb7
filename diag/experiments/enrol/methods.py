"""The detectors an enrolment benchmark compares, each made from one drone's healthy enrolment
audio alone and giving every clip a score that is 0 at its threshold (set for the asked
false-alarm rate on the enrolment audio, never on test data) and higher when more faulty.

- ``enrolled``: ``diag enroll`` (diag.enrolment), as a user runs it;
- ``distance``, ``fault_logit`` and ``stand_in``: its three terms alone (ranked only: no
  threshold of their own), to show what each adds;
- ``naive``: a clip's mean log spectrum, its distance to the nearest enrolled window of
  another enrolment file;
- ``five_commands``: the path of today before ``diag enroll`` (``five_commands.py``: diag
  import, propsim fit, diag inject, diag distract, diag finetune of the trunk on the
  enrolment audio and faults injected into it), the classifier's log-odds of "faulty", its
  threshold P(faulty) = 0.5 as ``diag predict``'s; fitted when asked (``five_commands_epochs``);
- ``shaft_orders``: the shaft-order levels against the blade-pass tone
  (``diag.core.baseline.order_features``, the rpm heard), in units of the drone's own enrolled
  spread per order: what a vibration engineer would do first;
- ``shaft_lines``: the prominence of every shaft-order line at half-hertz resolution
  (``diag.core.shaft_lines``), in units of the drone's own enrolled spread per cell: what the
  spectrogram's 7.8 Hz bins cannot resolve, where rotors a few per cent apart share a bin;
- ``enrolled_lines``: ``enrolled`` plus ``shaft_lines``, each in units of its own healthy
  spread (ranked only: the sum has no threshold of its own);
- ``ceiling`` (synthetic drones): a classifier on the same embedding, shown labelled faulty
  flights of this drone: what no owner has, and what the embedding can tell at best.

Beside them, ``left_out``: for each stand-in kind, ``diag enroll``'s detector fitted without
that kind's stand-ins, which judges the faults of that kind (the issue's faults of a kind
never used in enrolment).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import torch

from diag.core.baseline import order_features
from diag.core.feature_settings import FeatureSettings
from diag.core.features import spectrogram
from diag.core.model_file import LoadedModel, load_model
from diag.core.models import TERMS, equal_shape_batches
from diag.core.shaft_lines import line_prominence
from diag.enrolment.enrol import (
    EnrolConfig,
    embed_enrolment,
    enrolled_threshold,
    fit_enrolment,
    write_enrolment,
)
from diag.experiments.enrol.drones import RATE
from diag.experiments.enrol.five_commands import five_command_scorer

BATCH = 64
WINDOW = RATE  # baselines compare 1 s windows of the enrolment with whole judged clips
MIN_ORDER_SPREAD_DB = 1.0  # an order steadier than this is not trusted to a finer change
MIN_LINE_SPREAD_DB = 0.5  # a cell steadier than this is not trusted to a finer change
METHODS = ("enrolled", "distance", "fault_logit", "stand_in", "naive", "five_commands",
           "shaft_orders", "shaft_lines", "enrolled_lines", "ceiling")
THRESHOLDED = ("enrolled", "naive", "five_commands", "shaft_orders", "shaft_lines")
LEFT_OUT = "left_out"  # diag enroll with one stand-in kind left out, scored on that kind


def fit_methods(paths: list[Path], enrol_audio: list, blades: int, trunk: LoadedModel,
                rate: float, noise: str, seed: int, labelled_faults: list = (),
                five_commands_epochs: int | None = None, ceiling_healthy=None):
    """For one drone enrolled on ``paths`` (its audio ``enrol_audio``): a function from clips to
    {method: scores}, and what the enrolment said of itself. With ``labelled_faults`` (clips
    of this drone broken) the ceiling is fitted too, on ``ceiling_healthy`` (flights, the
    enrolment audio when None); with ``five_commands_epochs`` the five commands'
    classifier, fine-tuned for that many epochs."""
    config = EnrolConfig(false_alarm_rate=rate, noise=noise, blades=blades, seed=seed)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "drone.pt"
        embedded = embed_enrolment(paths, out, trunk, config, progress=False)
        write_enrolment(embedded, fit_enrolment(embedded, trunk, config), out, trunk, config)
        model = load_model(out)  # as diag enroll writes it: judged through its own file
    left_out = {kind: fit_enrolment(embedded, trunk, config, leave_out=kind).detector
                for kind in dict.fromkeys(embedded.stand_ins.kind)}
    naive = naive_scorer(enrol_audio, rate)
    shaft_orders = shaft_order_scorer(enrol_audio, blades, rate)
    shaft_lines, lines_spread = shaft_line_scorer(enrol_audio, blades, rate)

    ceiling = (ceiling_scorer(trunk, enrol_audio if ceiling_healthy is None else ceiling_healthy,
                              labelled_faults, seed)
               if len(labelled_faults) else None)
    optional = {"ceiling": ceiling, "five_commands": (
        None if five_commands_epochs is None else
        five_command_scorer(paths, blades, trunk, noise, seed, five_commands_epochs))}

    def judge(clips) -> dict:
        enrolled, lines = enrolled_scores(model, clips, left_out), shaft_lines(clips)
        return {**enrolled, "naive": naive(clips), "shaft_orders": shaft_orders(clips),
                "shaft_lines": lines, "enrolled_lines": enrolled["enrolled"] + lines / lines_spread,
                **{name: scorer(clips) for name, scorer in optional.items() if scorer is not None}}
    return judge, dict(model.metrics)


def ceiling_scorer(trunk: LoadedModel, healthy_flights, faults: list, seed: int):
    """What the same embedding tells when shown this drone broken: a logistic regression on
    the trunk's embeddings of 1 s windows, healthy flights (the enrolment's, and by default 25
    times as much audio in its place) against labelled faulty flights of every kind (in the
    enrolment's own place); a clip scores the mean log-odds of its windows. Ranked only: its
    threshold would need faulty recordings. The flights are embedded one at a time, so the
    audio is never all held at once."""
    from sklearn.linear_model import LogisticRegression
    from sklearn.preprocessing import StandardScaler

    healthy = np.concatenate([embeddings(trunk, windows_of([flight])[0])
                              for flight in healthy_flights])
    broken = embeddings(trunk, windows_of(faults)[0])
    rows = np.concatenate([healthy, broken])
    scaler = StandardScaler().fit(rows)
    classifier = LogisticRegression(C=1.0, max_iter=2000, class_weight="balanced",
                                    random_state=seed)
    classifier.fit(scaler.transform(rows), np.r_[np.zeros(len(healthy)), np.ones(len(broken))])

    def score(clips):
        out = []
        for clip in clips:
            windows, _ = windows_of([clip])
            z = scaler.transform(embeddings(trunk, windows))
            out.append(float(np.mean(classifier.decision_function(z))))
        return np.asarray(out)
    return score


def embeddings(trunk: LoadedModel, windows: list) -> np.ndarray:
    """The trunk's embedding of each window (of one length), in batches."""
    rows = []
    with torch.inference_mode():
        for start in range(0, len(windows), BATCH):
            specs = torch.stack([spectrogram(np.asarray(w, np.float32), trunk.features)
                                 for w in windows[start:start + BATCH]])
            rows.append(trunk.model.embed(specs).double().numpy())
    return np.concatenate(rows)


def enrolled_scores(loaded: LoadedModel, clips, left_out: dict) -> dict:
    """The enrolled detector's log-odds of "faulty" of each clip, each of its terms (of the
    clip's first window) in units of the drone's own healthy spread, and under ``left_out``
    ({kind: a detector on the same trunk whose stand-ins left that kind out}) the log-odds of
    each; clips of one length are judged in one batch, each embedded once."""
    detector, settings = loaded.model, loaded.features
    out = {name: np.empty(len(clips)) for name in ("enrolled", *TERMS)}
    out[LEFT_OUT] = {kind: np.empty(len(clips)) for kind in left_out}
    with torch.inference_mode():
        for batch in equal_shape_batches([len(c) for c in clips], BATCH):
            specs = torch.stack([spectrogram(np.asarray(clips[i], np.float32), settings)
                                 for i in batch])
            embedded = detector.window_embeddings(specs)
            terms = detector.in_healthy_units(detector.embedding_scores(embedded[0])).double()
            out["enrolled"][batch] = detector.judged(embedded)[:, 1].double().numpy()
            for k, name in enumerate(TERMS):
                out[name][batch] = terms[:, k].numpy()
            for kind, other in left_out.items():
                out[LEFT_OUT][kind][batch] = other.judged(embedded)[:, 1].double().numpy()
    return out


def windows_of(enrol_audio: list) -> tuple[list, np.ndarray]:
    """Non-overlapping 1 s windows of each enrolment file (a shorter file whole), and the file
    each came from."""
    windows, owner = [], []
    for index, clip in enumerate(enrol_audio):
        starts = range(0, max(1, len(clip) - WINDOW + 1), WINDOW)
        for start in starts:
            windows.append(np.asarray(clip[start:start + WINDOW], np.float64))
            owner.append(index)
    return windows, np.asarray(owner)


def naive_scorer(enrol_audio: list, rate: float):
    settings = FeatureSettings()
    log_spectrum = lambda x: spectrogram(np.asarray(x, np.float32), settings).mean(1).numpy()  # noqa: E731
    windows, owner = windows_of(enrol_audio)
    features = np.stack([log_spectrum(w) for w in windows])
    others = owner[:, None] != owner[None]  # never a window of its own file...
    if not others.any():
        others = ~np.eye(len(owner), dtype=bool)  # ...unless there is one file only
    nearest = np.where(others, _distances(features, features), np.inf).min(1)
    threshold = enrolled_threshold(nearest, rate)

    def score(clips):
        f = np.stack([log_spectrum(x) for x in clips])
        return _distances(f, features).min(1) - threshold
    return score


def _distances(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.sqrt(((a[:, None] - b[None]) ** 2).sum(-1))


def shaft_order_scorer(enrol_audio: list, blades: int, rate: float):
    windows, _ = windows_of(enrol_audio)
    levels = np.stack([order_features(w, RATE, blades) for w in windows])
    centre = levels.mean(0)
    scale = np.maximum(levels.std(0), MIN_ORDER_SPREAD_DB)

    def raw(clips):
        return rms_z(np.stack([order_features(np.asarray(x, np.float64), RATE, blades)
                               for x in clips]), centre, scale)
    threshold = enrolled_threshold(raw(windows), rate)
    return lambda clips: raw(clips) - threshold


def shaft_line_scorer(enrol_audio: list, blades: int, rate: float):
    """The shaft lines' scorer (0 at its threshold), and the spread of its held-out healthy
    scores. Each enrolment window is judged by the levels of the other files (every window
    when there is one file), so the threshold hears what differs between flights."""
    windows, owner = windows_of(enrol_audio)
    lines = np.stack([line_prominence(w, RATE, blades) for w in windows])
    held_out = np.empty(len(windows))
    for file in np.unique(owner):
        own = owner == file
        others = ~own if (~own).any() else own
        held_out[own] = rms_z(lines[own], *_line_levels(lines[others]))
    centre, scale = _line_levels(lines)
    threshold = enrolled_threshold(held_out, rate)

    def score(clips):  # a clip's lines: the mean over its windows
        judged = np.stack([np.mean([line_prominence(w, RATE, blades) for w in windows_of([x])[0]],
                                   axis=0) for x in clips])
        return rms_z(judged, centre, scale) - threshold
    return score, max(float(np.std(held_out)), 1e-3)


def _line_levels(lines: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return lines.mean(0), np.maximum(lines.std(0), MIN_LINE_SPREAD_DB)


def rms_z(features: np.ndarray, centre: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """Root mean square over cells of each row's standard score against the drone's own."""
    return np.sqrt(np.mean(((features - centre) / scale) ** 2, axis=1))
