"""A dataset folder (docs/ARCHITECTURE.md) read into a list of clips, and seeded stratified
splits of it.

Only ``path`` and ``label`` are required; ``condition``, ``thrust`` and ``airframe`` are kept
when present (evaluation breaks results down by them, three-class training needs
``condition``). Splits are stratified by class and, across several folders, by folder too, so
a small airframe is never left out of validation.
"""

from __future__ import annotations

import hashlib
import sys
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from propsim.io.dataset_folder import clip_path, manifest_path, read_manifest
from propsim.io.errors import UserError

LABELS = ("healthy", "faulty")
CLASS_SETS = {"binary": ("healthy", "faulty"), "three": ("healthy", "prop_a", "prop_b")}
OPTIONAL_COLUMNS = ("condition", "thrust", "airframe", "evidence")


@dataclass(frozen=True)
class Clip:
    path: Path  # absolute
    label: str  # healthy or faulty
    condition: str | None = None
    thrust: str | None = None
    airframe: str | None = None
    evidence: str | None = None  # real, injected or synthetic (docs/real_recordings.md)
    source: str = ""  # the dataset folder it came from


@dataclass(frozen=True)
class Dataset:
    name: str  # the folder, for messages
    clips: tuple[Clip, ...]
    columns: tuple[str, ...] = ()  # optional manifest columns present

    def __len__(self) -> int:
        return len(self.clips)

    def subset(self, clips: Iterable[Clip]) -> Dataset:
        return replace(self, clips=tuple(clips))

    def has(self, column: str) -> bool:
        return column in self.columns


def load_dataset(folder: str | Path) -> Dataset:
    """Read ``folder/manifest.csv`` (or a manifest path); every listed file must exist."""
    manifest = manifest_path(folder)
    root = manifest.parent
    rows, header = read_manifest(manifest)
    columns = tuple(c for c in OPTIONAL_COLUMNS if c in header)
    clips = tuple(_clip(root, row, line, manifest) for line, row in enumerate(rows, start=2))
    if not clips:
        raise UserError(f"{manifest}: lists no clips")
    missing = [c.path for c in clips if not c.path.is_file()]
    if missing:
        more = f" and {len(missing) - 1} more" if len(missing) > 1 else ""
        raise UserError(f"{manifest}: clip file {missing[0]} does not exist{more}")
    return Dataset(str(root), unique_clips(list(clips), str(manifest)), columns)


def load_datasets(folders: Sequence) -> Dataset:
    """Several folders (or Dataset objects) as one dataset."""
    parts = [f if isinstance(f, Dataset) else load_dataset(f) for f in folders]
    if not parts:
        raise UserError("no dataset given")
    columns = tuple(c for c in OPTIONAL_COLUMNS if all(p.has(c) for p in parts))
    name = parts[0].name if len(parts) == 1 else f"{len(parts)} datasets"
    return Dataset(name, unique_clips([c for p in parts for c in p.clips], name), columns)


def unique_clips(clips: list[Clip], where: str) -> tuple[Clip, ...]:
    """Each clip once, by the content of its file: a row listed twice, or one file copied
    under two names, would otherwise land in training and in test at once. Duplicates are
    merged with a warning; the same audio under two labels is refused."""
    kept: dict = {}
    dropped = 0
    for clip in clips:
        digest = file_digest(clip.path)
        first = kept.get(digest)
        if first is None:
            kept[digest] = clip
            continue
        if first.label != clip.label:
            raise UserError(f"{where}: {clip.path} and {first.path} hold the same audio but are "
                            f"labelled {clip.label} and {first.label}")
        dropped += 1
    if dropped:
        print(f"diag: warning: {where}: {dropped} duplicate clip(s) (same audio as another "
              f"row) merged, so no clip sits on both sides of a split", file=sys.stderr)
    return tuple(kept.values())


def file_digest(path: Path) -> str:
    """SHA-256 of the file, read in chunks: a whole flight's recording is never held."""
    with open(path, "rb") as handle:
        return hashlib.file_digest(handle, "sha256").hexdigest()


def targets(dataset: Dataset, classes: Sequence[str]) -> np.ndarray:
    """Class index of every clip: by ``label`` for healthy/faulty, by ``condition`` otherwise."""
    return np.array([class_index(c, classes, dataset.name) for c in dataset.clips], dtype=np.int64)


def class_index(clip: Clip, classes: Sequence[str], where: str = "") -> int:
    if tuple(classes) == CLASS_SETS["binary"]:
        return classes.index(clip.label)
    name = "healthy" if clip.label == "healthy" else clip.condition
    if name not in classes:
        raise UserError(f"{where or clip.path}: {clip.path.name} has condition {clip.condition!r}; "
                        f"classes {', '.join(classes)} need a condition column with those values")
    return list(classes).index(name)


def evidence_counts(dataset: Dataset) -> dict:
    """Clips per evidence kind and label, e.g. {"real": {"healthy": 20}, "injected": {...}}:
    what a model trained on ``dataset`` has heard (a model file keeps it)."""
    counts: dict = {}
    for clip in dataset.clips:
        kind = counts.setdefault(clip.evidence or "unstated", {})
        kind[clip.label] = kind.get(clip.label, 0) + 1
    return {k: dict(sorted(v.items())) for k, v in sorted(counts.items())}


def check_classes(dataset: Dataset, classes: Sequence[str]) -> None:
    """Training needs at least one clip of every class."""
    counts = np.bincount(targets(dataset, classes), minlength=len(classes))
    empty = [c for c, n in zip(classes, counts) if n == 0]
    if empty:
        raise UserError(f"{dataset.name}: no clips of class {', '.join(map(repr, empty))}; "
                        f"training needs every class ({', '.join(classes)})")


def split_counts(dataset: Dataset, counts: Sequence[int | None], classes: Sequence[str],
                 seed: int) -> list[Dataset]:
    """Per class, the first counts[0] shuffled clips, then counts[1], ...; None takes the rest."""
    groups = _groups(dataset, classes, by_source=False)
    parts = [[] for _ in counts]
    rng = np.random.default_rng(seed)
    for (_, label), members in groups:
        order = [members[i] for i in rng.permutation(len(members))]
        fixed = sum(n for n in counts if n is not None)
        if fixed > len(order):
            raise UserError(f"{dataset.name}: class {classes[label]!r} has {len(order)} clips, "
                            f"but {fixed} are asked for "
                            f"({' + '.join(str(n) for n in counts if n)})")
        start = 0
        for part, n in zip(parts, counts):
            stop = len(order) if n is None else start + n
            part.extend(order[start:stop])
            start = stop
    return [_in_order(dataset, p) for p in parts]


def split_fraction(dataset: Dataset, fraction: float, classes: Sequence[str],
                   seed: int, whole_airframes: bool = False) -> tuple[Dataset, Dataset]:
    """(rest, held out): ``fraction`` of each (folder, class) group held out, at least one.

    ``whole_airframes``: in a folder of several airframes (a fleet), ``fraction`` of its
    airframes are held out whole instead, so validation hears airframes training never did."""
    if not 0 < fraction < 1:
        raise UserError(f"validation fraction must lie between 0 and 1, got {fraction}")
    rng = np.random.default_rng(seed)
    kept, held = [], []
    groups = _groups(dataset, classes, by_source=True)
    if whole_airframes:
        groups = _airframe_groups(dataset, groups, fraction, rng, kept, held)
    for _, members in groups:
        order = [members[i] for i in rng.permutation(len(members))]
        n = max(1, int(round(fraction * len(order)))) if len(order) > 1 else 0
        held.extend(order[:n])
        kept.extend(order[n:])
    return _in_order(dataset, kept), _in_order(dataset, held)


def _airframe_groups(dataset: Dataset, groups: list, fraction: float, rng, kept: list,
                     held: list) -> list:
    """Split every folder of at least three airframes by airframe, into ``kept`` and ``held``;
    return the groups of the other folders, which split clip by clip as before."""
    by_folder: dict = {}
    for i, clip in enumerate(dataset.clips):
        by_folder.setdefault(clip.source, {}).setdefault(clip.airframe, []).append(i)
    fleets = {folder for folder, frames in by_folder.items() if len(frames) >= 3}
    for folder in sorted(fleets):
        names = sorted(by_folder[folder], key=str)
        n = max(1, int(round(fraction * len(names))))
        for rank, i in enumerate(rng.permutation(len(names))):
            (held if rank < n else kept).extend(by_folder[folder][names[i]])
    return [(key, members) for key, members in groups if key[0] not in fleets]


def select_shots(dataset: Dataset, shots: int, classes: Sequence[str],
                 seed: int) -> tuple[Dataset, Dataset]:
    """(K clips per class, everything else), seeded."""
    if shots < 1:
        raise UserError(f"shots: must be at least 1 clip per class, got {shots}")
    counts = np.bincount(targets(dataset, classes), minlength=len(classes))
    for name, n in zip(classes, counts):
        if shots > n:
            raise UserError(f"{dataset.name}: {shots} shots per class asked for, but class "
                            f"{name!r} has only {n} clips")
    picked, rest = split_counts(dataset, [shots, None], classes, seed)
    return picked, rest


def _groups(dataset: Dataset, classes, by_source: bool) -> list:
    """Clip indices grouped by class (and folder), in a fixed order so seeds replay."""
    labels = targets(dataset, classes)
    groups: dict = {}
    for i, (clip, label) in enumerate(zip(dataset.clips, labels)):
        groups.setdefault((clip.source if by_source else "", int(label)), []).append(i)
    return sorted(groups.items())


def _in_order(dataset: Dataset, indices: list[int]) -> Dataset:
    return dataset.subset(dataset.clips[i] for i in sorted(indices))


def _clip(root: Path, row: dict, line: int, manifest: Path) -> Clip:
    path, label = (row.get("path") or "").strip(), (row.get("label") or "").strip().lower()
    if not path:
        raise UserError(f"{manifest}, line {line}: empty path")
    if label not in LABELS:
        raise UserError(f"{manifest}, line {line}: label {label!r} is not healthy or faulty")
    extra = {c: (row.get(c) or "").strip() or None for c in OPTIONAL_COLUMNS}
    return Clip(path=clip_path(root, path, line, manifest), label=label, source=str(root),
                **extra)
