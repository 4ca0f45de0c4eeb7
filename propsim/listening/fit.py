"""A synthetic twin: an airframe fitted to real healthy recordings of one drone.

What is measured directly:

- **rpm** (``propsim.listening.rpm``, per recording): the mass is scaled so that the base's medium
  thrust level spins at the median rpm heard (rpm grows as sqrt(thrust)), and the low and high
  levels are set to the thrust of the 10th and 90th percentile rpm;
- **harmonic envelope**: the blade-pass harmonics' levels above the floor between them, fitted
  by a straight line in dB against harmonic number (the envelope is exp(-n / decay)).

What is searched: the broadband level, the background level and its colour, and the envelope
decay again, by coordinate descent on the log-spectral distance between the mean spectrum of
the recordings and that of a few twin clips (rendered with the same seeds for every
candidate, so that two candidates differ only by the parameter that changed).

``propsim`` never imports ``diag``: recordings are read here with soundfile, like propsim.io.audio.
"""

from __future__ import annotations

import textwrap
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from math import gcd
from pathlib import Path

import numpy as np
import soundfile as sf
from scipy.signal import resample_poly, welch

from propsim.datasets.airframe import THRUST_LEVELS, Airframe, parse_airframe
from propsim.datasets.recipe import sample_recipe
from propsim.io.errors import UserError
from propsim.io.files import write_text, yaml_text
from propsim.listening.rpm import track_rpm
from propsim.physics.rotor import GRAVITY, hover_rpm
from propsim.physics.synth import render

SPECTRUM_FFT = 2048  # the diag features' window: distances are measured at their resolution
BAND_HZ = (50.0, 4000.0)  # the band diag's features see (less the hum below 50 Hz)
RPM_OUTLIER = 0.15  # recordings further than this from the median rpm are octave slips
COLOURS = ("white", "pink", "brown")
SEARCH = {  # candidate values of each searched parameter (centres of its range)
    "broadband_db": np.arange(-24.0, 7.0, 3.0),
    "snr_db": np.arange(-15.0, 41.0, 5.0),
    "colour": COLOURS,
    "decay_factor": (0.5, 0.7, 1.0, 1.4, 2.0, 2.8),
}


@dataclass
class Fit:
    twin: Airframe
    rpm: dict  # median, p10, p90, recordings used
    decay_measured: float
    distance_base: float  # log-spectral distance, dB, real vs base clips
    distance_twin: float  # real vs twin clips

    def summary(self) -> str:
        return (f"rpm median {self.rpm['median']:.0f} (10% {self.rpm['p10']:.0f}, 90% "
                f"{self.rpm['p90']:.0f}, from {self.rpm['used']} of {self.rpm['heard']} "
                f"recordings; {self.rpm['heard'] - self.rpm['used']} left out as more than "
                f"{RPM_OUTLIER:.0%} from the median, octave slips); harmonic decay "
                f"{self.twin.propeller.harmonic_decay:.2f} (measured {self.decay_measured:.2f}); "
                f"broadband {_centre(self.twin.variation.broadband_db):+.0f} dB, background "
                f"{self.twin.background.colour} at SNR {_centre(self.twin.background.snr_db):.0f}"
                f" dB; log-spectral distance to the recordings: base {self.distance_base:.2f} "
                f"dB, twin {self.distance_twin:.2f} dB")


def load_recordings(paths: Sequence, sample_rate: int) -> list[np.ndarray]:
    """Every file (or audio file inside a folder) as float64 mono at ``sample_rate``."""
    files = []
    for p in map(Path, paths):
        if p.is_dir():
            files.extend(sorted(f for f in p.iterdir()
                                if f.suffix.lower() in (".wav", ".flac", ".ogg")))
        else:
            files.append(p)
    clips = []
    for f in files:
        try:
            data, rate = sf.read(str(f), dtype="float64", always_2d=True)
        except (sf.LibsndfileError, RuntimeError, OSError) as exc:
            raise UserError(f"{f}: cannot read audio: {str(exc).splitlines()[0]}") from None
        mono = data.mean(axis=1)
        if len(mono) < SPECTRUM_FFT or not np.isfinite(mono).all() or not np.any(mono):
            raise UserError(f"{f}: empty, silent, broken or shorter than {SPECTRUM_FFT} samples")
        step = gcd(int(rate), sample_rate)
        clips.append(mono if rate == sample_rate else
                     resample_poly(mono, sample_rate // step, int(rate) // step))
    if not clips:
        raise UserError(f"{', '.join(map(str, paths))}: no recordings found")
    return clips


def mean_spectrum(clips: Sequence[np.ndarray], fs: int) -> tuple[np.ndarray, np.ndarray]:
    """(frequencies, dB) of the clips' average Welch spectrum, each clip scaled to unit power
    first (a recording's gain says nothing about the drone)."""
    total = 0.0
    for clip in clips:
        freqs, power = welch(clip, fs, nperseg=min(SPECTRUM_FFT, len(clip)), nfft=SPECTRUM_FFT)
        total = total + power / power.sum()
    return freqs, 10 * np.log10(total / len(clips) + 1e-20)


def log_spectral_distance(freqs: np.ndarray, a_db: np.ndarray, b_db: np.ndarray) -> float:
    """RMS difference in dB over BAND_HZ, after removing the mean offset (gain)."""
    band = (freqs >= BAND_HZ[0]) & (freqs <= BAND_HZ[1])
    diff = a_db[band] - b_db[band]
    return float(np.sqrt(np.mean((diff - diff.mean()) ** 2)))


def fit_twin(recordings: Sequence, base: Airframe, n_clips: int = 6, seed: int = 0,
             name: str | None = None, log: Callable[[str], None] = lambda s: None) -> Fit:
    """Fit ``base`` to ``recordings`` (paths or arrays at the base's sample rate)."""
    fs = base.sample_rate
    clips = [np.asarray(r, float) for r in recordings] if len(recordings) and isinstance(
        recordings[0], np.ndarray) else load_recordings(recordings, fs)
    freqs, target = mean_spectrum(clips, fs)
    duration = float(np.clip(np.median([len(c) for c in clips]) / fs, 0.5, 6.0))

    rpm = fit_rpm(clips, fs, base.propeller.blades)
    decay = fit_decay(clips, fs, base.propeller.blades)
    log(f"rpm {rpm['median']:.0f} ({rpm['p10']:.0f} to {rpm['p90']:.0f}), decay {decay:.2f}")
    data = base.to_dict()
    data["name"] = name or f"{base.name}_twin"
    data["description"] = f"twin of {len(clips)} recordings, fitted to {base.name}"
    data["mass_kg"] = _mass_for(base, rpm["median"])
    medium = base.thrust.medium  # the level that spins at the median rpm, as in the base
    data["thrust"] = {"low": round(medium * min(0.97, (rpm["p10"] / rpm["median"]) ** 2), 4),
                      "medium": medium,
                      "high": round(medium * max(1.03, (rpm["p90"] / rpm["median"]) ** 2), 4)}

    def distance(values: dict) -> float:
        frame = _with(data, values, decay)
        return log_spectral_distance(freqs, target, _spectrum(frame, n_clips, duration, seed)[1])

    values = {"broadband_db": _centre(base.variation.broadband_db),
              "snr_db": _centre(base.background.snr_db), "colour": base.background.colour,
              "decay_factor": 1.0}
    best = distance(values)
    for _ in range(2):  # two rounds of coordinate descent
        for key, candidates in SEARCH.items():
            for candidate in candidates:
                trial = {**values, key: candidate}
                d = distance(trial)
                if d < best - 1e-9:
                    values, best = trial, d
        log(f"search: {values} -> {best:.2f} dB")
    twin = _with(data, values, decay)
    base_distance = log_spectral_distance(freqs, target,
                                          _spectrum(base, n_clips, duration, seed)[1])
    return Fit(twin, rpm, decay, base_distance, best)


def fit_rpm(clips: Sequence[np.ndarray], fs: int, blades: int) -> dict:
    """Median rpm of every recording; the median, 10th and 90th percentiles of those near it."""
    heard = np.array([track_rpm(c, fs, blades).median_rpm for c in clips])
    median = float(np.median(heard))
    near = heard[np.abs(heard / median - 1) < RPM_OUTLIER]
    return {"median": float(np.median(near)), "p10": float(np.percentile(near, 10)),
            "p90": float(np.percentile(near, 90)), "used": int(len(near)),
            "heard": int(len(heard))}


def write_twin(fit: Fit, out: str | Path) -> None:
    """The twin as a resolved airframe YAML, with what was fitted in a comment on top."""
    header = "".join(f"# {line}\n" for line in textwrap.wrap(
        f"Synthetic twin fitted by propsim fit: {fit.summary()}", 92))
    write_text(Path(out), header + yaml_text(fit.twin.to_dict()))


def fit_decay(clips: Sequence[np.ndarray], fs: int, blades: int, harmonics: int = 12) -> float:
    """exp(-n / decay) fitted to the blade-pass harmonics' levels above the floor, averaged in
    dB over the recordings; harmonics under 6 dB above the floor are left out."""
    levels = []
    for clip in clips:
        bpf = track_rpm(clip, fs, blades).median_bpf_hz
        freqs, power = welch(clip, fs, nperseg=min(len(clip), 8192))
        h = np.arange(1, harmonics + 1)
        h = h[h * bpf * 1.03 < min(BAND_HZ[1], 0.45 * fs)]
        tone = np.array([_band_mean(freqs, power, n * bpf, 0.03) for n in h])
        floor = np.array([_band_mean(freqs, power, (n + 0.5) * bpf, 0.05) for n in h])
        levels.append(np.pad(10 * np.log10(tone / floor), (0, harmonics - len(h)),
                             constant_values=np.nan))
    levels = np.array(levels)
    heard = ~np.isnan(levels).all(axis=0)  # harmonics below the band's top in some recording
    level = np.full(harmonics, -np.inf)
    level[heard] = np.nanmean(levels[:, heard], axis=0)
    n = np.flatnonzero(level > 6.0) + 1
    if len(n) < 3:
        return 10.0  # too few harmonics heard: keep the default envelope (docs/ARCHITECTURE.md)
    slope = np.polyfit(n, level[n - 1], 1)[0]  # dB per harmonic
    # amplitude exp(-n / decay) is -8.686 / decay dB per harmonic
    return float(np.clip(-8.686 / slope, 2.0, 40.0)) if slope < 0 else 40.0


def _with(data: dict, values: dict, decay: float) -> Airframe:
    """The airframe of ``data`` with the searched values put in (ranges of fixed width)."""
    d = {**data, "propeller": dict(data["propeller"]), "variation": dict(data["variation"]),
         "background": dict(data["background"])}
    d["propeller"]["harmonic_decay"] = round(float(decay * values["decay_factor"]), 3)
    b, s = float(values["broadband_db"]), float(values["snr_db"])
    d["variation"]["broadband_db"] = [b - 2.0, min(b + 2.0, 20.0)]
    d["background"]["snr_db"] = [s - 3.0, s + 3.0]
    d["background"]["colour"] = values["colour"]
    return parse_airframe(d, f"twin of {data['name']}")


def _spectrum(frame: Airframe, n_clips: int, duration: float, seed: int):
    """Mean spectrum of ``n_clips`` healthy clips, cycling through the thrust levels."""
    seeds = np.random.SeedSequence(seed).generate_state(n_clips)
    clips = [render(sample_recipe(frame, "healthy", THRUST_LEVELS[i % 3], int(s), duration))
             for i, s in enumerate(seeds)]
    return mean_spectrum(clips, frame.sample_rate)


def _mass_for(base: Airframe, rpm: float) -> float:
    """Mass whose hover (medium thrust) spins the base's props at ``rpm``: rpm^2 ~ thrust."""
    prop, n = base.propeller, base.rotors.count
    hover = hover_rpm(base.thrust.medium * base.mass_kg * GRAVITY / n, prop.diameter_in,
                      prop.thrust_coefficient)
    return round(base.mass_kg * (rpm / hover) ** 2, 4)


def _band_mean(freqs, power, centre, width) -> float:
    band = (freqs > centre * (1 - width)) & (freqs < centre * (1 + width))
    return float(power[band].mean()) + 1e-30 if band.any() else 1e-30


def _centre(r) -> float:
    return (r[0] + r[1]) / 2
