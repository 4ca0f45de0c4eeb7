"""Flights made of a drone's own held-out recordings, for ``diag latency --recordings``.

A flight is recordings joined end to end: in a seeded random order, each recording used once
and never looped, until the flight holds ``flight_s``; a recording at least that long is a
flight alone. Where one recording ends and the next begins is a *seam*: the sound jumps there
(another take, another distance, another thrust), which no real flight does, so the seams are
counted and reported, and an alarm whose window held one is told apart.

A share of the flights gets a break: the healthy head up to a drawn onset, then the tail with a
broken blade's tones added at the rpm heard in it (``propsim.listening.inject``, which has no
onset of its own, so the tail is injected alone and spliced on). The tail's own audio carries on
unchanged across the onset; only the added tones start there, faded in over ``FADE_S`` so the
splice is no click the detector could hear instead of the break.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from diag.core.feature_settings import check_rate
from diag.enrolment.recordings import find_audio_files
from diag.enrolment.stand_ins import inject_stand_in
from propsim.io.audio import read_audio, resample
from propsim.io.errors import UserError
from propsim.listening.heard import rotor_heard
from propsim.listening.rpm import estimate_bpf
from propsim.physics.damage import PAPER_FAULTS

# The break comes between these shares of a flight (the synthetic flights' own window,
# diag/online/env.py): a warm-up of healthy sound first, and time to hear it after.
ONSET_WINDOW = (0.2, 0.8)
FADE_S = 0.02  # the added tones rise over this long at the onset
BPF_SECONDS = 30.0  # a recording's blade-pass tone is heard on its first this many seconds


@dataclass(frozen=True)
class HeldOut:
    """One recording, checked: its length at the model's rate, and whether a rotor is heard."""

    path: str
    n_samples: int
    heard: bool
    bpf_hz: float  # its blade-pass tone, NaN when none is heard


@dataclass(frozen=True)
class Flight:
    index: int
    paths: tuple[str, ...]  # the recordings, in the order they play
    starts: tuple[int, ...]  # first sample of each recording in the flight
    n_samples: int
    onset_s: float | None = None  # when the blade breaks; None: a healthy flight
    kind: str | None = None  # prop_a or prop_b

    @property
    def seams(self) -> tuple[int, ...]:
        """Samples where one recording gives way to the next."""
        return self.starts[1:]


def read_held_out(paths, features) -> tuple[list[HeldOut], Callable[[str], np.ndarray]]:
    """Every recording named or under a named folder (``diag import``'s search), checked
    against the model's ``features``, and a reader of one at the model's rate. Files are read
    again when their flight is made, so memory holds one flight, not the whole set."""
    rate = features.sample_rate

    def read(path: str) -> np.ndarray:
        samples, file_rate = read_audio(path)
        check_rate(file_rate, features, path)
        return resample(samples, file_rate, rate).astype(np.float32)

    found = []
    for path in find_audio_files(paths):
        samples = read(str(path))
        heard = bool(rotor_heard(samples, rate).heard)
        bpf = float(estimate_bpf(samples[:int(BPF_SECONDS * rate)].astype(np.float64), rate)) \
            if heard else float("nan")
        found.append(HeldOut(str(path), len(samples), heard, bpf))
    return found, read


def plan_flights(recordings: list[HeldOut], rate: int, flight_s: float, seed: int,
                 broken_share: float) -> list[Flight]:
    """The flights, and which of them break when: shuffled under ``seed``, each heard
    recording once. Joined flights close once they reach ``flight_s``; what is left at the
    end joins the last joined flight (a flight alone is one recording, kept as it is)."""
    heard = [r for r in recordings if r.heard]
    total_s = sum(r.n_samples for r in heard) / rate
    if total_s < flight_s:
        unheard = len(recordings) - len(heard)
        raise UserError(f"latency: {total_s:.1f} s of audio with a rotor heard in "
                        f"{len(recordings)} recording(s) ({unheard} with none heard); one "
                        f"flight of {flight_s:g} s at least is needed (--flight-s)")
    rng = np.random.default_rng(seed)
    target = int(round(flight_s * rate))
    groups, current, joined = [], [], []
    for i in rng.permutation(len(heard)):
        r = heard[i]
        if r.n_samples >= target:
            groups.append([r])
            continue
        current.append(r)
        if sum(x.n_samples for x in current) >= target:
            groups.append(current)
            joined.append(len(groups) - 1)
            current = []
    if current and joined:
        groups[joined[-1]].extend(current)
    elif current:
        groups.append(current)
    n_broken = int(round(broken_share * len(groups)))
    broken = set(rng.choice(len(groups), n_broken, replace=False).tolist())
    flights = []
    for index, group in enumerate(groups):
        lengths = np.array([r.n_samples for r in group])
        starts = tuple(int(s) for s in np.concatenate([[0], np.cumsum(lengths)[:-1]]))
        n = int(lengths.sum())
        onset = kind = None
        if index in broken:
            onset = round(float(rng.uniform(*ONSET_WINDOW)) * n / rate, 3)
            kind = str(rng.choice(PAPER_FAULTS))  # a break in flight: a blade lost
        flights.append(Flight(index, tuple(r.path for r in group), starts, n, onset, kind))
    return flights


def flight_audio(flight: Flight, read: Callable[[str], np.ndarray]) -> np.ndarray:
    """The flight's recordings joined, healthy."""
    audio = np.concatenate([read(p) for p in flight.paths])
    if len(audio) != flight.n_samples:  # a file changed since it was planned
        raise UserError(f"latency: a recording of flight {flight.index} changed while it ran "
                        f"({', '.join(Path(p).name for p in flight.paths[:3])})")
    return audio


def tail_bpf_hz(flight: Flight, recordings: list[HeldOut], rate: int) -> float:
    """The blade-pass tone after the onset: the median of the tones its recordings were heard
    at one by one. Heard over the joined tail instead, the seams' jumps can make a harmonic
    win (a Mambo's tail read at three times its rpm)."""
    bpf = {r.path: r.bpf_hz for r in recordings}
    onset = int(round(flight.onset_s * rate))
    ends = list(flight.starts[1:]) + [flight.n_samples]
    tones = [bpf.get(p, np.nan) for p, end in zip(flight.paths, ends) if end > onset]
    tones = [t for t in tones if np.isfinite(t)]
    return float(np.median(tones)) if tones else float("nan")


def break_flight(audio: np.ndarray, rate: int, onset_s: float, kind: str, blades: int,
                 frame, rng: np.random.Generator, bpf_hz: float = float("nan")
                 ) -> tuple[np.ndarray, dict]:
    """``audio`` with ``frame``'s broken blade of ``kind`` from ``onset_s`` on, its rpm
    searched near ``bpf_hz`` (NaN: within the airframe's thrust range); UserError when the
    tail holds no blade-pass tone to put it at. Also what inject heard."""
    onset = int(round(onset_s * rate))
    tail = audio[onset:]
    broken, heard = inject_stand_in(tail, rate, frame, kind, rng, blades, bpf_hz)
    added = broken.astype(np.float64) - tail
    fade = min(len(added), max(1, int(FADE_S * rate)))
    added[:fade] *= np.linspace(0.0, 1.0, fade, endpoint=False)
    out = audio.copy()
    out[onset:] = np.clip(tail + added, -1.0, 1.0)
    return out, heard
