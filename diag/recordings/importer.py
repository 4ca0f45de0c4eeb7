"""`diag import`: a user's recordings become the dataset folder (docs/ARCHITECTURE.md).

Any file soundfile reads (it detects the format from the content, so a FLAC stream in a file
named .wav loads too), at any rate and channel count, is mixed to mono, resampled to 16 kHz and
cut into clips of ``clip_seconds`` (recordings shorter than that are kept whole when they hold
at least one analysis window). Each clip gets a label from one of four sources:

- ``label``: one label for everything;
- ``labels_csv``: a CSV of ``path,label`` (paths relative to the CSV's folder, or absolute);
- ``layout="kaist"``: the file names of the KAIST drone fault dataset (Yi, Choi, Lee, ICSV 2023),
  ``{drone}_{maneuver}_{N|MF1-4|PC1-4}_..._snr=X.wav``;
- otherwise the nearest enclosing folder named ``healthy`` or ``faulty``.

Files that cannot be read, are empty, silent or too short are listed and skipped; a source with
no usable audio at all is a UserError. The folder is built under a temporary name beside
``out`` and renamed into place at the end, so ``out`` is either the whole dataset or absent.
"""

from __future__ import annotations

import os
import platform
import re
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import soundfile as sf
import yaml

from diag.core.data import LABELS
from diag.core.features import FeatureSettings
from diag.recordings.kaist import kaist_fields
from propsim.io.audio import read_audio, resample, write_wav
from propsim.io.dataset_folder import (
    manifest_path,
    new_dataset_folder,
    read_manifest,
    read_table,
    write_manifest,
)
from propsim.io.drops import drops_line
from propsim.io.errors import UserError
from propsim.io.files import write_text, yaml_text
from propsim.io.limits import check_fits, free_disk_bytes

SAMPLE_RATE = FeatureSettings().sample_rate
MIN_SAMPLES = FeatureSettings().n_fft  # one analysis window
MAX_CLIP_S = 600.0
MAX_OVERLAP = 0.9
SILENCE_DBFS = -90.0  # below this RMS a file holds no drone (16-bit dither sits near -101 dBFS)
LAYOUTS = {"kaist": kaist_fields}  # corpus layouts whose file names carry the labels
# Extensions looked at inside folders; a file named on the command line is tried whatever its name.
AUDIO_EXTENSIONS = {f".{f.lower()}" for f in sf.available_formats()} | {".oga", ".aif", ".wave"}


@dataclass(frozen=True)
class Settings:
    clip_seconds: float = 6.0
    overlap: float = 0.0  # fraction of a clip shared with the next one
    label: str | None = None
    labels_csv: str | None = None
    layout: str | None = None
    include_motor_faults: bool = False
    airframe: str | None = None  # default: the name of each source folder

    def check(self) -> None:
        if not self.clip_seconds * SAMPLE_RATE >= MIN_SAMPLES:
            raise UserError(f"clip-seconds: must be at least one analysis window "
                            f"({MIN_SAMPLES / SAMPLE_RATE:g} s), got {self.clip_seconds}")
        if not self.clip_seconds <= MAX_CLIP_S:
            raise UserError(f"clip-seconds: at most {MAX_CLIP_S:g} s, got {self.clip_seconds}")
        if not 0 <= self.overlap <= MAX_OVERLAP:
            raise UserError(f"overlap: must lie in [0, {MAX_OVERLAP}] (more copies each sample "
                            f"into over {1 / (1 - MAX_OVERLAP):.0f} clips), got {self.overlap}")
        if sum(x is not None for x in (self.label, self.labels_csv, self.layout)) > 1:
            raise UserError("give at most one of --label, --labels and --layout")
        if self.label is not None and self.label not in LABELS:
            raise UserError(f"label: must be healthy or faulty, got {self.label!r}")
        if self.layout is not None and self.layout not in LAYOUTS:
            raise UserError(f"layout: must be one of {', '.join(LAYOUTS)}, got {self.layout!r}")


@dataclass
class Result:
    out: Path
    rows: list = field(default_factory=list)
    files_used: int = 0
    skipped: list = field(default_factory=list)  # (file, reason)
    reused: bool = False  # the same import was already there, so nothing was written


def import_recordings(sources: Sequence[str], out: str | Path, settings: Settings = Settings(),
                      log=None) -> Result:
    """Write the dataset folder ``out`` from ``sources`` (files or folders); return a summary.
    Skipped files are counted in the summary and listed in ``dataset.yaml``; ``log``, if given,
    also gets one line per skipped file as it is met. An ``out`` that already holds this very
    import (same sources and settings) is kept as it is (``reused``)."""
    settings.check()
    out = Path(out)
    labeller = _labeller(settings)
    files = find_files(sources)
    _check_disk(files, settings, out)
    result = Result(out)
    previous = _previous_import(out, sources, settings)
    if previous is not None:
        return previous
    with new_dataset_folder(out) as staging:
        for index, (source, path) in enumerate(files):
            rows, reason = _import_file(index, source, path, labeller, settings, staging)
            if reason:
                result.skipped.append((str(path), reason))
                if log is not None:
                    print(f"diag import: skipped {path}: {reason}", file=log)
            else:
                result.rows.extend(rows)
                result.files_used += 1
        if not result.rows:
            raise UserError(f"{', '.join(map(str, sources))}: no usable audio found; "
                            f"{drops_line(result.skipped, len(files), 'audio files')}")
        write_manifest(staging, result.rows, "imported")
        write_text(staging / "dataset.yaml", _description(sources, settings, result))
    return result


def audio_files(folder: str | Path) -> list[Path]:
    """The audio files under ``folder`` (by extension, hidden ones left out), sorted."""
    root = Path(folder)
    return [p for p in sorted(root.rglob("*"))
            if p.is_file() and p.suffix.lower() in AUDIO_EXTENSIONS
            and not any(part.startswith(".") for part in p.relative_to(root).parts)]


def find_files(sources: Sequence[str]) -> list[tuple[str, Path]]:
    """(source argument, file) pairs in a fixed order: sources as given, folders sorted."""
    if not sources:
        raise UserError("no source given")
    found = []
    for source in sources:
        root = Path(source)
        if root.is_file():
            found.append((source, root))
        elif root.is_dir():
            found.extend((source, p) for p in audio_files(root))
        else:
            raise UserError(f"{source}: no such file or folder")
    return _unique(found)


def _unique(found: list) -> list:
    """Each file once, whether named twice or reached from two sources: a file imported twice
    would put the same clip in training and in test."""
    seen, unique = set(), []
    for source, path in found:
        key = path.resolve()
        if key in seen:
            print(f"diag import: {path} is given more than once; imported once", file=sys.stderr)
            continue
        seen.add(key)
        unique.append((source, path))
    return unique


def _check_disk(files: list, settings: Settings, out: Path) -> None:
    """The clips' size from the files' lengths, refused before starting when it cannot fit."""
    seconds = 0.0
    for _, path in files:
        try:
            info = sf.info(str(path))
            seconds += info.frames / info.samplerate
        except (sf.LibsndfileError, RuntimeError, OSError, ZeroDivisionError):
            continue  # unreadable: skipped with its reason later
    need = seconds * SAMPLE_RATE * 4 / (1 - settings.overlap)
    check_fits(need, free_disk_bytes(out), f"{out}: the clips", "free some disk or lower "
               "--overlap")


def _import_file(index: int, source: str, path: Path, labeller, settings: Settings,
                 staging: Path) -> tuple[list, str | None]:
    """Clip rows of one file, or the reason it is skipped."""
    where = _relative(source, path)
    meta = labeller(where, path)
    if isinstance(meta, str):
        return [], meta
    try:
        samples, rate = read_audio(path)
    except UserError as exc:
        return [], str(exc).removeprefix(f"{path}: ")
    if _dbfs(samples) < SILENCE_DBFS:
        return [], f"silent (RMS below {SILENCE_DBFS:g} dBFS)"
    samples = resample(samples, rate, SAMPLE_RATE)
    if len(samples) < MIN_SAMPLES:
        return [], (f"{len(samples) / SAMPLE_RATE:.3f} s, shorter than one analysis window "
                    f"({MIN_SAMPLES / SAMPLE_RATE:g} s)")
    airframe = meta.pop("airframe", None) or settings.airframe or _source_name(source, path)
    stem = re.sub(r"[^A-Za-z0-9_.-]+", "-", path.stem)[:60]
    rows = []
    for k, start in enumerate(clip_starts(len(samples), settings.clip_seconds, settings.overlap)):
        clip = samples[start:start + _clip_length(len(samples), settings.clip_seconds)]
        name = f"clips/{index:05d}_{stem}_{k:03d}.wav"
        write_wav(staging / name, clip, SAMPLE_RATE)
        rows.append({"path": name, **meta, "evidence": "real", "airframe": airframe,
                     "duration_s": round(len(clip) / SAMPLE_RATE, 6), "sample_rate": SAMPLE_RATE,
                     "source_file": str(Path(source) / where) if where else source,
                     "source_rate": rate, "start_s": round(start / SAMPLE_RATE, 6)})
    return rows, None


def clip_starts(n: int, clip_seconds: float, overlap: float) -> list[int]:
    """First sample of each clip. A recording shorter than one clip is one clip; the tail after
    the last whole clip is dropped, so every clip of a long recording has the same length."""
    length = int(round(clip_seconds * SAMPLE_RATE))
    if n <= length:
        return [0]
    hop = max(1, int(round(length * (1 - overlap))))
    return list(range(0, n - length + 1, hop))


def _clip_length(n: int, clip_seconds: float) -> int:
    return min(n, int(round(clip_seconds * SAMPLE_RATE)))


# --- labels -------------------------------------------------------------------------------

def _labeller(settings: Settings):
    """A function (path inside its source, file) -> row fields, or the reason to skip the file."""
    if settings.label is not None:
        fields = {"label": settings.label, "condition": settings.label, "faulty_rotor": ""}
        return lambda where, path: dict(fields)
    if settings.labels_csv is not None:
        return _csv_labeller(Path(settings.labels_csv))
    if settings.layout is not None:
        fields = LAYOUTS[settings.layout]
        return lambda where, path: fields(path.name, settings.include_motor_faults)
    return _folder_label


def _folder_label(where: str, path: Path):
    """The nearest enclosing folder named healthy or faulty labels the file."""
    for part in reversed(path.parent.parts):
        if part.lower() in LABELS:
            return {"label": part.lower(), "condition": part.lower(), "faulty_rotor": ""}
    return ("no label: not under a healthy/ or faulty/ folder "
            "(or give --label, --labels or --layout)")


def _csv_labeller(table: Path):
    rows, _ = read_table(table, ("path", "label"), "labels")
    labels = {}
    for line, row in enumerate(rows, start=2):
        label = (row["label"] or "").strip().lower()
        if label not in LABELS:
            raise UserError(f"{table}, line {line}: label {label!r} is not healthy or faulty")
        condition = (row.get("condition") or "").strip() or label
        labels[_key(table.parent / (row["path"] or "").strip())] = {
            "label": label, "condition": condition, "faulty_rotor": ""}

    def lookup(where, path):
        fields = labels.get(_key(path))
        return dict(fields) if fields else f"not listed in {table}"
    return lookup


def _key(path: Path) -> str:
    return os.path.normcase(os.path.abspath(path))


# --- output -------------------------------------------------------------------------------

def _previous_import(out: Path, sources, settings: Settings) -> Result | None:
    """The Result of ``out`` when it already holds this import; refuses another import there."""
    if not out.is_dir() or not any(out.iterdir()):
        return None
    try:
        made = yaml.safe_load((out / "dataset.yaml").read_text())
    except (OSError, yaml.YAMLError):
        made = None
    if not (isinstance(made, dict) and made.get("made_by") == "diag import"
            and (out / "manifest.csv").is_file()):
        raise UserError(f"{out}: already exists and is not empty; use another --out folder")
    if made.get("settings") != _settings_record(sources, settings):
        raise UserError(f"{out}: holds an import of other sources or settings; remove it "
                        f"(rm -r {out}) to import again, or use another --out folder")
    rows = read_manifest(manifest_path(out))[0]
    skipped = [(d["file"], d["reason"]) for d in made.get("skipped", [])]
    return Result(out, rows, made.get("files_used", 0), skipped, reused=True)


def _settings_record(sources, settings: Settings) -> dict:
    return {"sources": [str(s) for s in sources], "sample_rate": SAMPLE_RATE,
            "min_samples": MIN_SAMPLES, "silence_dbfs": SILENCE_DBFS, **settings.__dict__}


def _description(sources, settings: Settings, result: Result) -> str:
    """dataset.yaml: how the folder was made, with no timestamps (same input, same bytes)."""
    counts = {}
    for row in result.rows:
        counts[row["condition"]] = counts.get(row["condition"], 0) + 1
    data = {
        "made_by": "diag import",
        "settings": _settings_record(sources, settings),
        "clips": len(result.rows), "clips_by_condition": dict(sorted(counts.items())),
        "files_used": result.files_used,
        "skipped": [{"file": f, "reason": r} for f, r in result.skipped],
        "versions": {"numpy": np.__version__, "soundfile": sf.__version__,
                     "libsndfile": sf.__libsndfile_version__,
                     "python": platform.python_version()},
    }
    return yaml_text(data)


def _relative(source: str, path: Path) -> str:
    root = Path(source)
    return "" if root == path else str(path.relative_to(root))


def _source_name(source: str, path: Path) -> str:
    root = Path(source).resolve()
    return (root if root.is_dir() else root.parent).name or "recording"


def _dbfs(samples: np.ndarray) -> float:
    rms = float(np.sqrt(np.mean(np.square(samples, dtype=np.float64))))
    return 20 * np.log10(rms) if rms > 0 else -np.inf
