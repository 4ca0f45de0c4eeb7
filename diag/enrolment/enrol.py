"""``diag enroll``: a drone's healthy recordings become that drone's own detector.

1. The recordings are cut into the streaming detector's windows; windows with no rotor heard
   are left out (recordings.py).
2. Each window, and a copy of it with real noise mixed in (a noise bank, at a drawn SNR), is
   embedded by a pretrained propnet or streamnet (the shipped fleet model unless told
   otherwise).
3. Faulty stand-ins (a damaged propeller's tones added at the rpm heard, one of every kind
   propsim makes: propsim.listening.inject) are made from windows of every fold, each with a
   noise copy of its own.
4. A Gaussian over the healthy embeddings is the drone's healthy sound (gaussian.py), and a
   stand-in head (a logistic regression, healthy against stand-ins) the way damage
   moves this drone's embedding (drone_fit.py). A window's score adds three measures, each
   standardised by the drone's own held-out healthy windows: its Mahalanobis distance, the
   trunk's own fault log-odds (what the fleet model learnt damage to sound like, read
   relative to this drone's level rather than propsim's) and the head's log-odds, each from
   a fit that never saw the window's fold. Measured by diag run enrol (docs/enrolment.md),
   each term adds to what the others rank, and the sum keeps the distance's false alarms on
   real drones. The threshold is the quantile of the held-out scores (with one flight, its
   noise copies' too: ``drone_fit.calibration_terms``) at the asked false-alarm rate, never
   under a normal tail at that rate (``enrolled_threshold``): no recorded fault is needed.
   With one flight the distance is left out (``drone_fit.term_weights``). The stand-ins' own
   held-out scores fill the report: which faults of propsim's kind this drone's own noise
   would hide, not what a real break sounds like.
5. Each embedded stage is saved beside the model until the model is written, so an
   interrupted enrolment run again resumes where it stopped (resume.py).
6. The detector (``EnrolledDetector``: the trunk, the Gaussian, the head, the threshold) is a
   model file like any other, so ``diag predict``, ``diag watch``, ``StreamingDetector`` and
   ``diag export`` take it as they are; the report is written beside it, and the streaming alarm,
   set on the held-out healthy streams (alarm.py), in its ``detector.json``.
"""

from __future__ import annotations

import sys
from dataclasses import asdict, dataclass
from pathlib import Path
from statistics import NormalDist

import numpy as np
import torch

from diag.core.features import spectrogram
from diag.core.model_file import LoadedModel, save_model
from diag.core.models import (
    TRUNKS,
    EnrolledDetector,
    embedding_size,
    enrolled_score,
    equal_shape_batches,
    fault_log_odds,
    trunk_model_name,
)
from diag.enrolment.alarm import MARGIN, enrolled_rule
from diag.enrolment.drone_fit import (
    DroneFit,
    calibration_terms,
    fit_drone,
    held_out_terms,
    term_weights,
)
from diag.enrolment.gaussian import fold_of_windows, one_flight_caution
from diag.enrolment.recordings import WINDOW_S, Recording, bpf_disagreement, read_recordings
from diag.enrolment.report import report_paths, write_report
from diag.enrolment.resume import StageStore
from diag.enrolment.stand_ins import SEED_OFFSET, StandIns, make_stand_ins, taught
from diag.online.detector_file import write_rule_file
from propsim.datasets.noise_bank import noise_mix, noisy_copy
from propsim.datasets.seeds import clip_seeds
from propsim.io.console import progress_disabled
from propsim.io.errors import UserError

BATCH = 64
MIN_SPREAD = 1e-3  # no spread collapses to 0: the scores' units stay finite


@dataclass(frozen=True)
class EnrolConfig:
    false_alarm_rate: float = 0.01  # of held-out healthy windows above the threshold
    noise: str = "real"  # the bank of the noise copies (propsim.datasets.noise_bank)
    noise_snr_db: tuple[float, float] = (5.0, 20.0)
    base: str | None = None  # airframe whose damage the stand-ins copy; None: by blades
    blades: int = 2
    seed: int = 0
    stand_in_windows: int = 60  # windows that each give one stand-in of every fault kind

    def __post_init__(self):
        if not 0.0 < self.false_alarm_rate < 0.5:
            raise UserError(f"false-alarms: a rate above 0 and below 50%, got "
                            f"{self.false_alarm_rate:g}")
        if not 1 <= self.blades <= 8:
            raise UserError(f"blades: 1 to 8 blades per propeller, got {self.blades}")


@dataclass
class Windows:
    """Every window of the enrolment, in recording order, and where each came from."""

    audio: list  # float32 arrays of WINDOW_S (a shorter clip whole)
    recording: np.ndarray  # index of its recording
    flight: np.ndarray  # index of its flight: a recording, or a part of one between silences
    fold: np.ndarray


@dataclass
class Embedded:
    """Everything enrolment embedded of one drone: its windows and their noise copies, the
    stand-ins and theirs (rows: embeddings; ``*_logit``: the trunk's fault log-odds)."""

    recordings: list[Recording]
    windows: Windows
    stand_ins: StandIns
    raw: np.ndarray
    raw_logit: np.ndarray
    noisy: np.ndarray
    noisy_logit: np.ndarray
    faulty: np.ndarray
    faulty_logit: np.ndarray
    faulty_noisy: np.ndarray
    stages: StageStore

    @property
    def flights(self) -> int:
        return len(np.unique(self.windows.flight))


@dataclass
class Fitted:
    """The detector fitted on an ``Embedded``, and its held-out scores (0 is not the
    threshold here: ``threshold`` is)."""

    detector: EnrolledDetector
    threshold: float
    spread: float
    held_out: np.ndarray
    held_out_noisy: np.ndarray
    stand_in_scores: np.ndarray


def enrol(paths, out: str | Path, trunk: LoadedModel, config: EnrolConfig = EnrolConfig(),
          progress: bool | None = None) -> dict:
    """Enrol the drone heard in ``paths``: writes the report beside ``out``, then the model file
    ``out`` (atomically, last), and returns what the report says."""
    embedded = embed_enrolment(paths, out, trunk, config, progress)
    return write_enrolment(embedded, fit_enrolment(embedded, trunk, config), out, trunk, config)


def embed_enrolment(paths, out: str | Path, trunk: LoadedModel, config: EnrolConfig,
                    progress: bool | None = None) -> Embedded:
    """Steps 1 to 3 and the embedding: every stage saved in ``out``'s stage folder as done."""
    if trunk_model_name(trunk.model) is None:
        raise UserError(f"{trunk.path}: enrolment embeds windows with a {' or '.join(TRUNKS)} "
                        f"model, got {trunk.name}")
    settings = trunk.features
    recordings = read_recordings(paths, settings.sample_rate, progress)
    windows = cut_windows(recordings, settings.sample_rate)
    copies = noise_copies(windows.audio, config, settings.sample_rate)
    stand_ins = make_stand_ins(windows, recordings, config, settings.sample_rate)
    stand_in_copies = noise_copies(stand_ins.audio, config, settings.sample_rate,
                                   config.seed + SEED_OFFSET)
    embed = embedder(trunk.model, settings, trunk.classes.index("healthy"), progress)
    stages = StageStore(out, trunk.path, _say)
    raw, raw_logit = stages("healthy", windows.audio,
                            lambda audio: embed(audio, "enrol: healthy windows"))
    noisy, noisy_logit = stages("noise_copies", copies,
                                lambda audio: embed(audio, "enrol: noise copies"))
    faulty, faulty_logit = stages("stand_ins", stand_ins.audio,
                                  lambda audio: embed(audio, "enrol: stand-ins"))
    faulty_noisy, _ = stages("stand_in_copies", stand_in_copies,
                             lambda audio: embed(audio, "enrol: stand-ins' noise copies"))
    return Embedded(recordings, windows, stand_ins, raw, raw_logit, noisy, noisy_logit, faulty,
                    faulty_logit, faulty_noisy, stages)


def fit_enrolment(e: Embedded, trunk: LoadedModel, config: EnrolConfig,
                  leave_out: str | None = None) -> Fitted:
    """Steps 4 and 5: the detector and its held-out scores. ``leave_out`` names a stand-in
    kind that the fit never sees (``diag run enrol``'s kinds left out); its stand-ins are
    still scored."""
    windows, stand_ins = e.windows, e.stand_ins
    seen = taught(stand_ins.signature_db, np.asarray(stand_ins.kind, dtype=object) != leave_out)
    fitted = np.concatenate([e.raw, e.noisy])
    fitted_folds = np.concatenate([windows.fold, windows.fold])
    broken = np.concatenate([e.faulty[seen], e.faulty_noisy[seen]])
    broken_folds = np.concatenate([stand_ins.fold[seen], stand_ins.fold[seen]])
    held_raw, held_noisy, held_faulty = held_out_terms(
        fitted, fitted_folds, broken, broken_folds,
        [(e.raw, e.raw_logit, windows.fold), (e.noisy, e.noisy_logit, windows.fold),
         (e.faulty, e.faulty_logit, stand_ins.fold)], config.seed)
    calibration = calibration_terms(held_raw, held_noisy, e.flights)
    standard = {**standardiser(calibration), "term_weight": term_weights(e.flights)}
    calibrated = combined(standard, calibration)
    threshold = enrolled_threshold(calibrated, config.false_alarm_rate)
    spread = max(float(np.std(calibrated)), MIN_SPREAD)
    settings = trunk.features
    detector = build_detector(trunk.model, fit_drone(fitted, broken, config.seed),
                              trunk.classes.index("healthy"),
                              {**standard, "threshold": threshold, "spread": spread},
                              settings.frames_for_seconds(WINDOW_S))
    return Fitted(detector, threshold, spread, combined(standard, held_raw),
                  combined(standard, held_noisy), combined(standard, held_faulty))


def write_enrolment(e: Embedded, fit: Fitted, out: str | Path, trunk: LoadedModel,
                    config: EnrolConfig) -> dict:
    """Step 6: the report, the model file (atomically, last) and the alarm's settings."""
    settings, windows = trunk.features, e.windows
    rule, peak = enrolled_rule((fit.held_out - fit.threshold) / fit.spread, windows.flight)
    summary = {
        "recordings": [_described(r, settings.sample_rate) for r in e.recordings],
        "windows": len(windows.audio), "flights": e.flights, "window_s": WINDOW_S,
        "threshold": fit.threshold,
        "spread": fit.spread, "folds": int(len(np.unique(windows.fold))),
        "held_out": fit.held_out.tolist(), "held_out_noisy": fit.held_out_noisy.tolist(),
        "stand_ins": {**e.stand_ins.described(), "score": fit.stand_in_scores.tolist()},
        "caution": _cautions(e.recordings, e.flights), "trunk": trunk.path,
        "config": asdict(config), "alarm": {**rule.describe(), "healthy_peak": peak},
    }
    summary["report"] = str(write_report(summary, out))  # before the model: a model file
    try:  # is a finished enrolment, and a report without one is taken back
        save_model(out, fit.detector, "enrolled", settings, ["healthy", "faulty"],
                   train_config={"model": "enrolled", "enrolment": {
                       "config": asdict(config), "trunk": trunk.path,
                       "recordings": summary["recordings"], "windows": len(windows.audio)}},
                   metrics=_metrics(summary, config))
    except BaseException:
        for path in report_paths(out):
            path.unlink(missing_ok=True)
        raise
    e.stages.finish()
    enrolled_s = sum(r["heard_s"] for r in summary["recordings"])
    write_rule_file(out, rule.describe(), 1, WINDOW_S, "diag enroll",
                    f"its own held-out healthy recordings ({enrolled_s:.0f} s; threshold "
                    f"{MARGIN:g}x the highest CUSUM statistic they reached, {peak:.2f})", None)
    return summary


def enrolled_threshold(held_out: np.ndarray, rate: float) -> float:
    """The held-out scores' quantile at ``rate``, and never under a normal tail at that rate
    (their mean plus z standard deviations): a minute of audio holds a few dozen independent
    seconds, and the top 1% of so few says little about the tail a later flight will meet."""
    empirical = float(np.quantile(held_out, 1.0 - rate, method="higher"))
    normal = float(np.mean(held_out) + NormalDist().inv_cdf(1.0 - rate) * np.std(held_out))
    return max(empirical, normal)


def standardiser(terms: np.ndarray) -> dict:
    """Centre and scale of each raw score (``models.TERMS``, one column each) on the drone's
    held-out healthy windows (the ``EnrolledDetector`` buffers of the same names)."""
    return {"term_centre": terms.mean(axis=0),
            "term_scale": np.maximum(terms.std(axis=0), MIN_SPREAD)}


def combined(standard: dict, terms: np.ndarray) -> np.ndarray:
    """The score ``EnrolledDetector.score`` gives, of held-out raw scores."""
    return enrolled_score(terms, standard["term_centre"], standard["term_scale"],
                          standard["term_weight"])


def cut_windows(recordings: list[Recording], rate: int) -> Windows:
    """The windows of every recording; each flight (a recording, or each part of one between
    silences) is one of the folds' units, as a whole file is."""
    audio, owner, flight, position = [], [], [], []
    for index, r in enumerate(recordings):
        flight.extend(len(set(flight)) + r.flights(rate))
        for start in r.starts:
            audio.append(r.samples[start:start + r.window])
            owner.append(index)
            position.append(start / max(1, len(r.samples) - r.window + 1))
    flight = np.asarray(flight, dtype=int)
    return Windows(audio, np.asarray(owner), flight,
                   fold_of_windows(flight, np.asarray(position)))


def noise_copies(audio: list, config: EnrolConfig, rate: int, seed: int | None = None) -> list:
    """One copy of each window with noise of the configured bank mixed in at a drawn SNR
    (drawn from ``seed``, the config's by default): the detector learns that wind, birds or
    engines over the drone are still healthy, and a break under them still broken."""
    mix = noise_mix(config.noise, config.noise_snr_db)
    seeds = clip_seeds(config.seed if seed is None else seed, len(audio))
    out = []
    for window, seed in zip(audio, seeds):
        mixed, _ = noisy_copy(window, mix, rate, np.random.default_rng(seed))
        out.append(mixed.astype(np.float32))
    return out


def embedder(model: torch.nn.Module, settings, healthy: int, progress):
    """A function from windows (audio) to their embeddings (rows) and the trunk's fault
    log-odds, in batches, as ``EnrolledDetector.scores`` makes them."""
    from tqdm import tqdm

    def embed(audio: list, desc: str) -> tuple[np.ndarray, np.ndarray]:
        rows = np.empty((len(audio), embedding_size(model)))
        fault_logits = np.empty(len(audio))
        # Windows of one length batch together (a recording of short clips has several).
        batches = equal_shape_batches([len(a) for a in audio], BATCH)
        with torch.inference_mode():
            for batch in tqdm(batches, desc=desc, unit="batch",
                              disable=progress_disabled(progress)):
                specs = torch.stack([spectrogram(audio[i], settings) for i in batch])
                embedding = model.embed(specs)
                rows[batch] = embedding.double().numpy()
                fault_logits[batch] = fault_log_odds(model.head(embedding).double(),
                                                     healthy).numpy()
        return rows, fault_logits

    return embed


def build_detector(trunk: torch.nn.Module, fit: DroneFit, healthy: int, statistics: dict,
                   window_frames: int) -> EnrolledDetector:
    gaussian = fit.gaussian
    detector = EnrolledDetector(dict(trunk.kwargs), len(gaussian.centre), window_frames, healthy,
                                trunk_model=trunk_model_name(trunk))
    detector.trunk.load_state_dict(trunk.state_dict())
    values = {"centre": gaussian.centre, "scale": gaussian.scale,
              "precision": gaussian.precision, "direction": fit.direction,
              "offset": fit.offset, **statistics}
    for name, value in values.items():
        getattr(detector, name).copy_(torch.as_tensor(value, dtype=torch.float32))
    return detector.eval()


def _cautions(recordings: list[Recording], flights: int) -> str | None:
    said = (bpf_disagreement(recordings), one_flight_caution(flights))
    return "; ".join(c for c in said if c) or None


def _say(message: str) -> None:
    print(f"diag enroll: {message}", file=sys.stderr)


def _described(r: Recording, rate: int) -> dict:
    return {"path": r.path, "seconds": round(len(r.samples) / rate, 2),
            "heard_s": round(r.heard_s(rate), 2), "windows": len(r.starts),
            "flights": len(set(r.flights(rate))),
            "unheard_windows": r.unheard_windows,
            "bpf_hz": None if not np.isfinite(r.bpf_hz) else round(r.bpf_hz, 1)}


def _metrics(summary: dict, config: EnrolConfig) -> dict:
    held_out = np.asarray(summary["held_out"])
    noisy = np.asarray(summary["held_out_noisy"])
    faulty = np.asarray(summary["stand_ins"]["score"])
    t = summary["threshold"]
    return {"enrolled_s": round(sum(r["heard_s"] for r in summary["recordings"]), 2),
            "held_out_false_alarms": float(np.mean(held_out > t)),
            "held_out_noisy_false_alarms": float(np.mean(noisy > t)),
            "stand_ins_detected": float(np.mean(faulty > t)) if len(faulty) else None,
            "asked_false_alarm_rate": config.false_alarm_rate}
