"""The figures of one drone's scores, as ICSV31 and DCASE Task 2 score anomaly detectors:
ROC-AUC, and pAUC over false-positive rates up to 0.1 (the area there over 0.1, DCASE's
normalisation, so chance is 0.05 and a perfect detector 1), with false alarms and detections
at the threshold set without test data (score > 0).

Every figure is per SNR band; "pooled" figures put the bands' clips together (each healthy
clip against each faulty clip of every band), "audible" keeps faults whose signature against
the clip's own noise is at least AUDIBLE_SIGNATURE_DB, heard at SNR >= 0 dB.
"""

from __future__ import annotations

import numpy as np
from sklearn.metrics import roc_auc_score, roc_curve

from propsim.listening.inject import AUDIBLE_SIGNATURE_DB

MAX_FPR = 0.1
LOUD_BANDS = ("raw", "20", "10", "0")  # SNR >= 0 dB


def auc(healthy, faulty) -> float | None:
    if not len(healthy) or not len(faulty):
        return None
    return float(roc_auc_score(_labels(healthy, faulty), np.r_[healthy, faulty]))


def pauc(healthy, faulty, max_fpr: float = MAX_FPR) -> float | None:
    """Area under the ROC curve for false-positive rates up to ``max_fpr``, over ``max_fpr``."""
    if not len(healthy) or not len(faulty):
        return None
    fpr, tpr, _ = roc_curve(_labels(healthy, faulty), np.r_[healthy, faulty])
    stop = np.searchsorted(fpr, max_fpr, side="right")
    x = np.r_[fpr[:stop], max_fpr]
    y = np.r_[tpr[:stop], np.interp(max_fpr, fpr, tpr)]
    return float(np.trapezoid(y, x) / max_fpr)


def _labels(healthy, faulty) -> np.ndarray:
    return np.r_[np.zeros(len(healthy)), np.ones(len(faulty))]


def share(flags) -> float | None:
    return float(np.mean(flags)) if len(flags) else None


def drone_figures(scores: dict, judged, thresholded: bool) -> dict:
    """Figures of one method on one drone. ``scores``: band -> {"healthy", "faulty"} arrays;
    ``judged`` gives each faulty clip's kind, severity and signature."""
    kinds = np.asarray(judged.kind)
    audible = np.asarray(judged.signature_db, dtype=float) >= AUDIBLE_SIGNATURE_DB
    severity = np.asarray([np.nan if s is None else s for s in judged.severity], dtype=float)
    bands = list(scores)
    loud = [b for b in bands if b in LOUD_BANDS]

    def pooled(selected_bands, keep=None):
        h = np.concatenate([scores[b]["healthy"] for b in selected_bands])
        f = np.concatenate([scores[b]["faulty"][keep if keep is not None else slice(None)]
                            for b in selected_bands])
        return h, f

    out = {"auc": {b: auc(scores[b]["healthy"], scores[b]["faulty"]) for b in bands},
           "pauc": {b: pauc(scores[b]["healthy"], scores[b]["faulty"]) for b in bands},
           "auc_pooled": auc(*pooled(bands)), "pauc_pooled": pauc(*pooled(bands)),
           "auc_audible": auc(*pooled(loud, audible)), "pauc_audible": pauc(*pooled(loud, audible)),
           "auc_by_kind": {k: auc(*pooled(loud, kinds == k)) for k in dict.fromkeys(kinds)},
           "auc_audible_by_kind": {k: auc(*pooled(loud, (kinds == k) & audible))
                                   for k in dict.fromkeys(kinds)},
           "auc_by_severity": _by_severity(pooled, loud, kinds, severity),
           "faults": int(len(kinds)), "audible": int(audible.sum()),
           "healthy": int(len(scores[bands[0]]["healthy"]))}
    if thresholded:
        out |= {"false_alarms": {b: share(scores[b]["healthy"] > 0) for b in bands},
                "detected": {b: share(scores[b]["faulty"] > 0) for b in bands},
                "detected_audible": share(pooled(loud, audible)[1] > 0),
                "detected_by_kind": {k: share(pooled(loud, kinds == k)[1] > 0)
                                     for k in dict.fromkeys(kinds)}}
    return out


def _by_severity(pooled, loud, kinds, severity) -> dict:
    """AUC of each kind's milder and harsher half (split at that kind's median severity)."""
    out = {}
    for kind in dict.fromkeys(kinds):
        values = severity[kinds == kind]
        if len(values) < 2 or np.isnan(values).any() or np.ptp(values) == 0:
            continue  # one severity (the paper's breaks): no halves to tell apart
        middle = np.median(values)
        out[f"{kind} mild"] = auc(*pooled(loud, (kinds == kind) & (severity <= middle)))
        out[f"{kind} harsh"] = auc(*pooled(loud, (kinds == kind) & (severity > middle)))
    return out


def left_out_figures(scores: dict, judged) -> dict:
    """Each kind's ROC-AUC (all and audible, SNR >= 0 dB) under the detector whose stand-ins
    left that kind out. ``scores``: kind -> band -> {"healthy", "faulty"} arrays."""
    out: dict = {"auc_by_kind": {}, "auc_audible_by_kind": {}}
    for kind, by_band in scores.items():
        figures = drone_figures(by_band, judged, False)
        for key in out:
            out[key][kind] = figures[key].get(kind)
    return out
