"""What ``diag latency`` compares its detector with, on the same flights: the paper-style
baseline (the same model judging back-to-back clips, the alarm at the end of the first clip it
calls faulty) and the field baselines on the shaft-order metric (``field_baselines``),
calibrated on the calibration flights as ours is."""

from __future__ import annotations

import numpy as np
import torch

from diag.core.features import spectrogram
from diag.core.models import clip_probabilities
from diag.online import field_baselines as field_rules
from diag.online.detect import StreamingDetector
from diag.online.latency_calibration import DEFAULT_CRITERION, calibration_keys, choose_threshold
from diag.online.latency_metrics import outcome_metrics
from propsim.io.errors import UserError


@torch.inference_mode()
def baseline_alarm(detector: StreamingDetector, samples: np.ndarray,
                   clip_s: float, judge=None) -> float | None:
    """End of the first back-to-back clip the model calls faulty (its most probable class is not
    healthy), or None; a partial clip at the end of the flight is not judged. ``judge``: a
    ``window_judge`` for a model that judges a clip whole (propnet); default torch's
    ``clip_probabilities``, as ``diag evaluate`` judges a clip."""
    fs = detector.features.sample_rate
    size = int(round(clip_s * fs))
    if size < detector.features.n_fft:
        raise UserError(f"baseline_clip_s: {clip_s} s is shorter than one STFT frame")
    specs = [spectrogram(samples[i:i + size], detector.features)
             for i in range(0, len(samples) - size + 1, size)]
    if not specs:
        return None
    if judge is None or detector.model.fixed_frames:
        probs = clip_probabilities(detector.model, specs).numpy()
    else:  # one window per clip: its class probabilities are the clip's
        probs = judge(torch.stack(specs).numpy())
    called = np.flatnonzero(probs.argmax(axis=1) != detector.healthy_index)
    return float((called[0] + 1) * size / fs) if len(called) else None


def baseline_score(flights: list, clip_s: float) -> dict:
    return {"clip_s": clip_s,
            "rule": f"alarm at the end of the first {clip_s:g} s clip called faulty",
            **outcome_metrics(flights, [f["baseline_alarm_s"] for f in flights])}


def field_baseline_scores(calibration: list, reported: list, target: float,
                          criterion: str = DEFAULT_CRITERION) -> dict:
    """Each field baseline (diag/online/field_rules.py) at the most sensitive threshold whose
    false alarms on the calibration flights stay within ``target``, scored on the reported
    flights like ours."""
    scale = field_rules.standardiser(calibration)
    out = {}
    for name in field_rules.RULES:
        cal = [field_rules.statistics(name, f, scale) for f in calibration]
        rep = [field_rules.statistics(name, f, scale) for f in reported]
        sweep = [{"threshold": float(t), **calibration_keys(outcome_metrics(
            calibration, field_rules.alarm_times(calibration, cal, t)))}
            for t in field_rules.threshold_grid(cal)]
        threshold, reached = choose_threshold(sweep, target, criterion)
        out[name] = {"threshold": threshold, "calibration_target_reached": reached,
                     **outcome_metrics(reported,
                                       field_rules.alarm_times(reported, rep, threshold))}
    return out
