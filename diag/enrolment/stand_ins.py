"""Faulty stand-ins: a damaged propeller's tones added to the drone's own healthy windows at the
rpm heard in them (propsim.listening.inject), one of every kind propsim makes: the reference
paper's blades broken short (prop_a, prop_b) and each of propsim.physics.damage's kinds
(chipped tip, bent blade, added mass, cracked blade) at a severity drawn from the base
airframe's range.

The audible ones (``taught``) teach the enrolled detector's stand-in head which way damage
moves this drone's sound (drone_fit.py), and in the report they measure which faults of
propsim's kind this drone's own noise would hide. Stand-ins are made from windows spread
over every fold, so each is judged by a fit that never saw the window it was made from.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from propsim.datasets.airframe import load_airframe
from propsim.io.errors import UserError
from propsim.listening.inject import AUDIBLE_SIGNATURE_DB, INJECTED_KINDS, draw_injection, inject

KINDS = INJECTED_KINDS  # every kind of damage propsim renders
BASE_BY_BLADES = {2: "quad_b", 3: "quad_9in_3blade"}  # whose damaged propellers to copy
BPF_SEARCH = 1.3  # the rpm is searched this far either side of the recording's blade-pass tone
SEED_OFFSET = 104_729  # keeps the stand-ins' draws apart from the noise copies'
TAUGHT_AT_LEAST = 20  # so few stand-ins would give the head a direction per noise draw


@dataclass
class StandIns:
    audio: list = field(default_factory=list)
    fold: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    kind: list = field(default_factory=list)
    signature_db: list = field(default_factory=list)
    not_made: int = 0  # windows where inject heard no blade-pass tone to put a fault at

    def described(self) -> dict:
        return {"kind": self.kind, "signature_db": self.signature_db, "not_made": self.not_made}


def taught(signature_db, among: np.ndarray) -> np.ndarray:
    """Which stand-ins (of those ``among`` allows) teach the stand-in head: the ones the
    drone's own sound does not hide (audible: signature at least AUDIBLE_SIGNATURE_DB), and never
    fewer than the TAUGHT_AT_LEAST loudest. A stand-in buried under the drone's own shaft
    orders sounds like its healthy window, so labelled faulty it teaches the head that
    window's noise, not which way damage moves the sound."""
    signature = np.where(among, np.asarray(signature_db, dtype=float), -np.inf)
    keep = signature >= AUDIBLE_SIGNATURE_DB
    if keep.sum() < TAUGHT_AT_LEAST:
        keep = np.zeros(len(signature), bool)
        keep[np.argsort(-signature)[:min(TAUGHT_AT_LEAST, int(np.sum(among)))]] = True
    return keep


def base_airframe(blades: int, base: str | None = None):
    """The airframe whose damaged propellers are copied: ``base``, else one of that blade count."""
    return load_airframe(base or BASE_BY_BLADES.get(blades, "quad_b"))


def inject_stand_in(samples: np.ndarray, rate: int, frame, kind: str, rng,
                    blades: int | None = None, bpf_hz: float = float("nan")):
    """``samples`` with ``frame``'s damaged propeller of ``kind`` added (``blades`` per
    propeller when given), its rpm searched within BPF_SEARCH of ``bpf_hz`` when that is
    known; and what inject heard, with the level (and a damage kind's severity) drawn.
    UserError when no blade-pass tone is heard to put the fault at."""
    injection = draw_injection(frame, kind, rng)
    if blades is not None:
        injection["blades"] = blades
    if np.isfinite(bpf_hz):
        injection["bpf_range_hz"] = [bpf_hz / BPF_SEARCH, bpf_hz * BPF_SEARCH]
    audio, heard = inject(samples, rate, injection)
    severity = {"severity": injection["severity"]} if "severity" in injection else {}
    return audio, {**heard, "level_db": round(injection["level_db"], 2), **severity}


def make_stand_ins(windows, recordings: list, config, rate: int) -> StandIns:
    """One stand-in of every kind from each of up to ``config.stand_in_windows`` windows."""
    frame = base_airframe(config.blades, config.base)
    n = len(windows.audio)
    picks = np.unique(np.linspace(0, n - 1, min(n, config.stand_in_windows)).round().astype(int))
    rng = np.random.default_rng(config.seed + SEED_OFFSET)
    made = StandIns()
    folds = []
    for i in picks:
        bpf = recordings[windows.recording[i]].bpf_hz
        for kind in KINDS:
            try:
                audio, heard = inject_stand_in(windows.audio[i], rate, frame, kind, rng,
                                               config.blades if config.base is None else None,
                                               bpf)
            except UserError:
                made.not_made += 1
                continue
            made.audio.append(audio)
            made.kind.append(kind)
            made.signature_db.append(heard["signature_db"])
            folds.append(windows.fold[i])
    made.fold = np.asarray(folds, dtype=int)
    return made
