"""Real noise mixed into clips: a bank of noise files and the recipe step that draws from it.

A detector trained on propsim's own background only takes wind, engines or birds for a broken
blade. Mixing real recordings of such sounds into training clips, healthy and faulty alike, at a
drawn signal-to-noise ratio, teaches it that they say nothing about the propellers.

The step is drawn into the recipe (``draw_noise_mix``: which file, where in it, at what SNR) and
applied purely at render (``propsim.physics.noise_mix``), so a mixed clip re-renders from its recipe
alone,
given the same noise folder. A bank is named by a spec:

- ``esc50-train``: ESC-50 folds 1 to 3 of the shared real data (never fold 4);
- ``esc50-test``: ESC-50 fold 4, held out for testing;
- ``soundscape``: the 24 h outdoor soundscape of the shared real data;
- ``real``: ``esc50-train`` and ``soundscape`` together, the default for training;
- any folder of the user's own noise (every audio file under it);
- ``synthetic``: propsim.physics.distractor's stand-ins (voices, birds, engines, wind).

Built-in names are resolved against $PROPDIAG_REALDATA, else ``../shared/realdata`` (from the
working folder, then from the repository), at draw and at render time: the recipe stores
``realdata`` and the path inside it, so it does not depend on where the data sits. Without the
shared data a built-in bank falls back to the synthetic distractors and says so in one line.
"""

from __future__ import annotations

import csv
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import soundfile as sf

from propsim.io.audio import read_audio
from propsim.io.audio_blocks import BLOCK, LONG_S, file_info, mono_blocks, scan_audio
from propsim.io.errors import UserError
from propsim.physics.distractor import draw_distractor
from propsim.physics.noise_mix import (
    REALDATA,
    REALDATA_VARIABLE,
    SYNTHETIC,
    mix_noise,
    realdata_root,
    rms,
)

BUILT_IN = ("esc50-train", "esc50-test", "soundscape", "real")
DEFAULT_SNR_DB = (-5.0, 20.0)  # drone re noise; low end: noise as loud as a far drone
SILENT_RMS = 1e-4  # about -80 dBFS: a file this quiet adds nothing but its own hiss
# Shorter than this, a file looped to a clip's length is its own period's tone, not noise (one
# or two samples loop into a tone at Nyquist): refused, naming the file.
MIN_NOISE_S = 0.1
AUDIO_SUFFIXES = (".wav", ".flac", ".ogg", ".aiff", ".aif")


@dataclass(frozen=True)
class NoiseBank:
    """Noise files to draw from: ``root`` (``realdata``, an absolute folder, or ``synthetic``),
    their paths inside it and their lengths in seconds."""

    spec: str
    root: str
    files: tuple[str, ...] = ()
    durations_s: tuple[float, ...] = ()

    @property
    def synthetic(self) -> bool:
        return self.root == SYNTHETIC

    def describe(self) -> str:
        if self.synthetic:
            return "synthetic distractors (propsim.physics.distractor)"
        return f"{self.spec} ({len(self.files)} files)"


@dataclass(frozen=True)
class NoiseMix:
    """What a dataset mixes into every clip: a bank and the range the SNR is drawn from."""

    bank: NoiseBank
    snr_db: tuple[float, float] = DEFAULT_SNR_DB

    def settings(self) -> dict:
        """What dataset.yaml records, so a resumed folder mixes the same noise."""
        return {"noise": self.bank.describe(), "noise_root": self.bank.root,
                "noise_snr_db": list(self.snr_db)}


def load_noise_bank(spec: str, announce: bool = True) -> NoiseBank:
    """The bank a spec names (see the module docstring); a user's folder is checked file by file
    and refused when empty, unreadable or all silent."""
    if spec == SYNTHETIC:
        return NoiseBank(SYNTHETIC, SYNTHETIC)
    if spec in BUILT_IN:
        root = realdata_root()
        if root is None:
            if announce:
                print(f"noise: no shared real data (../shared/realdata or ${REALDATA_VARIABLE}) "
                      f"for {spec!r}; mixing propsim's synthetic distractors instead",
                      file=sys.stderr)
            return NoiseBank(SYNTHETIC, SYNTHETIC)
        return _built_in(spec, root)
    return _user_folder(Path(spec))


def noise_mix(spec: str, snr_db=DEFAULT_SNR_DB) -> NoiseMix:
    """The mix a bank spec and an SNR range name ('LO,HI' or a pair): the range checked first,
    then the bank (a user's folder file by file)."""
    snr = parse_snr_range(snr_db)
    return NoiseMix(load_noise_bank(spec), snr)


# Drone-to-noise ratios a mix may draw from: below MIN_SNR_DB the noise (ten times the drone's
# level) drowns what the labels describe; above MAX_SNR_DB nothing of it is heard.
MIN_SNR_DB, MAX_SNR_DB = -20.0, 60.0


def parse_snr_range(text) -> tuple[float, float]:
    """'LO,HI' (dB) or a two-item list, MIN_SNR_DB <= LO <= HI <= MAX_SNR_DB."""
    try:
        parts = text.split(",") if isinstance(text, str) else list(text)
        lo, hi = (float(p) for p in parts)
    except (TypeError, ValueError):
        raise UserError(f"noise-snr: expected a range LO,HI in dB, got {text!r}") from None
    if not (np.isfinite(lo) and np.isfinite(hi)) or lo > hi:
        raise UserError(f"noise-snr: expected LO <= HI, both finite, got {lo}, {hi}")
    if lo < MIN_SNR_DB or hi > MAX_SNR_DB:
        raise UserError(f"noise-snr: LO and HI must lie between {MIN_SNR_DB:g} and "
                        f"{MAX_SNR_DB:g} dB (below, the noise drowns the drone the labels "
                        f"describe; above, none of it is heard), got {lo:g}, {hi:g}")
    return lo, hi


def draw_noise_mix(bank: NoiseBank, snr_db: tuple[float, float], duration_s: float,
                   rng: np.random.Generator) -> dict:
    """The noise step of one clip's recipe, in a fixed order of draws."""
    snr = float(rng.uniform(*snr_db))
    if bank.synthetic:
        return {"bank": SYNTHETIC, "snr_db": snr,
                "distractor": draw_distractor(rng, duration_s)}
    index = int(rng.integers(len(bank.files)))
    spare = max(0.0, bank.durations_s[index] - duration_s)
    return {"bank": bank.root, "spec": bank.spec, "file": bank.files[index],
            "offset_s": float(rng.uniform(0.0, spare)), "snr_db": snr}


def noisy_copy(samples: np.ndarray, mix: NoiseMix, fs: int,
               rng: np.random.Generator) -> tuple[np.ndarray, dict]:
    """``samples`` with a noise step drawn from ``mix`` mixed in, clipped to full scale, and the
    step: one copy of a clip in other noise, for training, enrolment and ``diag distract``."""
    step = draw_noise_mix(mix.bank, mix.snr_db, len(samples) / fs, rng)
    return np.clip(mix_noise(samples, step, fs), -1.0, 1.0), step


def _built_in(spec: str, root: Path) -> NoiseBank:
    parts = {"real": ("esc50-train", "soundscape")}.get(spec, (spec,))
    files, durations = [], []
    for part in parts:
        if part == "soundscape":
            found = sorted((root / "soundscapes" / "clips").glob("*.wav"))
            found = [str(p.relative_to(root)) for p in found]
        else:
            found = _esc50(root, {"esc50-train": {"1", "2", "3"}, "esc50-test": {"4"}}[part])
        files += found
        durations += [sf.info(str(root / f)).duration for f in found]
    if not files:
        raise UserError(f"{root}: noise {spec!r} has no files there")
    return NoiseBank(spec, REALDATA, tuple(files), tuple(durations))


def _esc50(root: Path, folds: set) -> list[str]:
    """ESC-50 pieces of the given folds, the near-silent ones left out."""
    labels = root / "esc50" / "labels.csv"
    try:
        with open(labels, newline="", encoding="utf-8") as handle:
            rows = list(csv.DictReader(handle))
    except OSError as exc:
        raise UserError(f"{labels}: cannot read: {exc.strerror or exc}") from None
    return [f"esc50/{r['path']}" for r in rows
            if r["fold"] in folds and r.get("near_silent", "False") != "True"]


def _user_folder(folder: Path) -> NoiseBank:
    if not folder.is_dir():
        raise UserError(f"{folder}: --noise must be a folder of noise recordings or one of "
                        f"{', '.join(BUILT_IN + (SYNTHETIC,))}")
    paths = sorted(p for p in folder.rglob("*") if p.suffix.lower() in AUDIO_SUFFIXES)
    if not paths:
        raise UserError(f"{folder}: noise folder holds no audio files "
                        f"({', '.join(AUDIO_SUFFIXES)})")
    files, durations = [], []
    for path in paths:
        loudness, seconds = _centred_rms(path)  # an unreadable file is refused here
        if seconds < MIN_NOISE_S:
            raise UserError(f"{path}: noise file lasts {seconds:.3g} s; a noise file must last "
                            f"at least {MIN_NOISE_S:g} s (a shorter one loops into a tone)")
        if loudness > SILENT_RMS:
            files.append(str(path.relative_to(folder)))
            durations.append(seconds)
    if not files:
        raise UserError(f"{folder}: every noise file is silent (RMS under {SILENT_RMS})")
    return NoiseBank(str(folder), str(folder.resolve()), tuple(files), tuple(durations))


def _centred_rms(path: Path) -> tuple[float, float]:
    """RMS of the file with its mean removed, and its length in seconds; a file longer than
    ``LONG_S`` is scanned in blocks (never held whole), a shorter one read whole as before."""
    rate, frames = file_info(path)
    if frames <= LONG_S * rate:
        samples, rate = read_audio(path, "float64")
        return rms(samples - samples.mean()), len(samples) / rate
    info = scan_audio(path)  # read_audio's refusals, in blocks
    total = sum(float(b.sum()) for b in mono_blocks(path, BLOCK, dtype="float64"))
    mean = total / info.frames
    energy = sum(float(np.square(b - mean).sum())
                 for b in mono_blocks(path, BLOCK, dtype="float64"))
    return float(np.sqrt(energy / info.frames)) + 1e-12, info.frames / info.rate
