"""Labelled datasets per airframe: the dataset folder of docs/ARCHITECTURE.md, resumable and
worker-independent.

Each clip is written as ``clips/<id>.wav`` and then ``clips/<id>.json`` (its manifest row, the
recipe inside), both under temporary names first. A clip is done exactly when its row file
exists, so a run that is interrupted and started again renders only what is missing, and
``manifest.csv`` is written last, in a fixed order, from the row files.
"""

from __future__ import annotations

import json
import os
import platform
import shutil
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import yaml
from tqdm import tqdm

from propsim import __version__
from propsim.datasets.airframe import CONDITIONS, THRUST_LEVELS, Airframe
from propsim.datasets.noise_bank import NoiseMix
from propsim.datasets.recipe import sample_recipe
from propsim.datasets.seeds import clip_seeds
from propsim.io.audio import write_wav
from propsim.io.console import progress_disabled
from propsim.io.dataset_folder import generated_row, write_manifest
from propsim.io.errors import UserError
from propsim.io.files import write_json, write_text, yaml_text
from propsim.io.limits import (
    available_memory_bytes,
    check_fits,
    free_disk_bytes,
    max_workers,
)
from propsim.io.lock import exclusive_lock
from propsim.io.processes import die_with_parent
from propsim.io.schema import parse_yaml, read_yaml_text
from propsim.physics.damage import DAMAGE_KINDS
from propsim.physics.synth import render_with_rpm

MAX_CHUNK = 8  # a clip takes tens of ms to render; a hand-off well under one
MIN_DURATION_S = 0.1  # shorter clips hold no full spectrogram frame
MAX_DURATION_S = 3600.0
MAX_CLIPS = 1_000_000
RENDER_BYTES_PER_SAMPLE = 100  # peak memory of render(), measured at about 86
ROW_BYTES = 4000  # a clip's row file and manifest row, recipe inside
# Releases before 0.1.1 left this lock file in the folder; a resume removes it.
OLD_LOCK_FILE = ".propsim.lock"


def cell_counts(clips_per_cell: int | dict) -> dict:
    """Clips per (condition, thrust) cell for each condition: one number for the paper's
    conditions, or a mapping that may also name propsim.physics.damage's kinds (kept only when above
    0, so the settings of a paper-only dataset stay as they were)."""
    counts = clips_per_cell if isinstance(clips_per_cell, dict) else dict.fromkeys(
        CONDITIONS, clips_per_cell)
    known = CONDITIONS + DAMAGE_KINDS
    unknown = set(counts) - set(known)
    if unknown:
        raise UserError(f"clips-per-cell: unknown condition {sorted(unknown)[0]!r}; "
                        f"use {', '.join(known)}")
    counts = {c: counts.get(c, 0) for c in known if c in CONDITIONS or counts.get(c)}
    if any(not isinstance(n, int) or n < 0 for n in counts.values()) or not any(counts.values()):
        raise UserError("clips-per-cell: must be whole numbers, at least one above 0, "
                        f"got {counts}")
    total = sum(counts.values()) * len(THRUST_LEVELS)
    if total > MAX_CLIPS:
        raise UserError(f"clips-per-cell: {total} clips in all is more than {MAX_CLIPS}; "
                        f"split the dataset")
    return counts


def clip_plan(frame: Airframe, clips_per_cell: int | dict, duration_s: float,
              seed: int) -> list[dict]:
    """Every clip of the dataset, in manifest order, each with its own seed from the root seed."""
    counts = cell_counts(clips_per_cell)
    cells = [(c, t, k) for c in counts for t in THRUST_LEVELS for k in range(counts[c])]
    return [{"id": f"{frame.name}_{c}_{t}_{k:04d}", "condition": c, "thrust": t,
             "seed": clip_seed, "duration_s": duration_s}
            for (c, t, k), clip_seed in zip(cells, clip_seeds(seed, len(cells)))]


def check_duration(duration_s: float, sample_rate: int, workers: int = 1) -> None:
    """A clip length that gives real samples and fits in memory, refused with one line."""
    if not MIN_DURATION_S <= duration_s <= MAX_DURATION_S:
        raise UserError(f"duration: must lie between {MIN_DURATION_S} and {MAX_DURATION_S:g} "
                        f"seconds, got {duration_s}")
    check_fits(RENDER_BYTES_PER_SAMPLE * duration_s * sample_rate * workers,
               available_memory_bytes(), f"rendering {workers} clip(s) of {duration_s:g} s at "
               f"once", "use a shorter --duration or fewer --workers")


def render_clip(frame: Airframe, condition: str, thrust: str, seed: int, duration_s: float,
                fault_onset_s=None, damaged_length_in=None,
                noise: NoiseMix | None = None) -> tuple[np.ndarray, dict]:
    """Samples and the sidecar of one clip: its recipe plus the mean rpm of each rotor."""
    check_duration(duration_s, frame.sample_rate)
    recipe = sample_recipe(frame, condition, thrust, seed, duration_s, fault_onset_s,
                           damaged_length_in, noise=noise)
    samples, rotor_rpm = render_with_rpm(recipe)
    return samples, {**recipe, "rotor_rpm": rotor_rpm}


def rendered_job(frame: Airframe, job: dict,
                 noise: NoiseMix | None = None) -> tuple[np.ndarray, dict]:
    """Samples and manifest row of one planned clip (a pure function of the job)."""
    samples, sidecar = render_clip(frame, job["condition"], job["thrust"], job["seed"],
                                   job["duration_s"], noise=noise)
    return samples, generated_row(sidecar, f"clips/{job['id']}.wav")


def write_clip(clips: Path, job: dict, samples: np.ndarray, row: dict, sample_rate: int) -> None:
    """The clip, then its row file: a clip is done exactly when its row file exists."""
    write_wav(clips / f"{job['id']}.wav", samples, sample_rate)
    write_json(clips / f"{job['id']}.json", row)


def _make_clip(frame: Airframe, job: dict, clips_dir: str, noise: NoiseMix | None = None) -> str:
    write_clip(Path(clips_dir), job, *rendered_job(frame, job, noise), frame.sample_rate)
    return job["id"]


def generate(frame: Airframe, out: str | Path, clips_per_cell: int | dict = 20,
             duration_s: float = 6.0, seed: int = 0, workers: int = 1,
             progress: bool | None = None, noise: NoiseMix | None = None,
             executor=None) -> Path:
    """Write (or finish writing) the dataset folder ``out`` and return it.

    ``clips_per_cell`` is the number of clips per condition and thrust level, or a mapping from
    condition to that number (e.g. ``{"healthy": 2, "prop_a": 1, "prop_b": 1}`` for balanced
    healthy/faulty classes). ``noise`` mixes a noise bank into every clip (a recipe step).
    ``executor``: None renders in this machine's processes (``workers`` of them); a
    ``propsim.datasets.executors.RayExecutor`` renders on Ray. The bytes are the same either way.
    """
    clips_per_cell = cell_counts(clips_per_cell)
    check_run(workers, duration_s, frame.sample_rate)
    plan = clip_plan(frame, clips_per_cell, duration_s, seed)
    settings = _settings(frame, clips_per_cell, duration_s, seed)
    if noise is not None:  # only then, so folders made without noise resume as before
        settings.update(noise.settings())
    with writing_folder(out) as out:
        clips = prepare_folder(out, settings)
        render_plan([frame] * len(plan), plan, clips, workers, f"propsim {frame.name}", progress,
                    noise, executor)
    return out


def check_run(workers: int, duration_s: float, sample_rate: int) -> None:
    """Refuse a worker count or clip length that would hurt the machine, before any work."""
    if not 1 <= workers <= max_workers():
        raise UserError(f"workers: must lie between 1 and {max_workers()} (four per core), "
                        f"got {workers}")
    check_duration(duration_s, sample_rate, workers)


@contextmanager
def writing_folder(out: str | Path):
    """The output folder, created if need be and locked for this run alone; a run that fails
    before its first clip leaves nothing behind (no stray dataset.yaml)."""
    out = Path(out)
    _refuse_foreign_folder(out)
    created = not out.exists()
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"{out}: cannot write the output folder: {exc.strerror or exc}") from None
    with exclusive_lock(out, str(out)):
        (out / OLD_LOCK_FILE).unlink(missing_ok=True)
        try:
            yield out
        except BaseException:
            _remove_if_nothing_made(out, created)
            raise


def render_plan(frames: list[Airframe], plan: list[dict], clips: Path, workers: int, desc: str,
                progress: bool | None = None, noise: NoiseMix | None = None,
                executor=None) -> None:
    """Render what is missing of ``plan`` after checking the disk, then write the manifest."""
    _clean_stale_temporaries(clips)
    todo = [(f, job) for f, job in zip(frames, plan) if not row_done(clips, job)]
    need = sum(4 * job["duration_s"] * f.sample_rate + ROW_BYTES for f, job in todo)
    check_fits(need, free_disk_bytes(clips), f"{clips.parent}: {len(todo)} clips",
               "free some disk, or ask for fewer or shorter clips")
    render_jobs(frames, plan, clips, workers, desc, progress, noise, executor)
    rows = [json.loads((clips / f"{job['id']}.json").read_text()) for job in plan]
    write_manifest(clips.parent, rows, "generated")


def _refuse_foreign_folder(out: Path) -> None:
    """Only an empty folder or one of our own (it has dataset.yaml) is written into."""
    if out.exists() and not out.is_dir():
        raise UserError(f"{out}: exists and is not a folder; --out names a dataset folder")
    ours = {OLD_LOCK_FILE, "clips"}  # what a run killed before dataset.yaml can leave
    if (out.is_dir() and any(p.name not in ours for p in out.iterdir())
            and not (out / "dataset.yaml").is_file()):
        raise UserError(f"{out}: holds files but no dataset.yaml, so it is not a propsim "
                        f"dataset to resume; use another --out folder")


def row_done(clips: Path, job: dict) -> bool:
    """Whether the clip of ``job`` is finished: its row file exists, names the clip's own seed
    and path, and its WAV is there. A row that disagrees with the plan is refused."""
    row_file = clips / f"{job['id']}.json"
    if not row_file.exists():
        return False
    try:
        row = json.loads(row_file.read_text())
        agrees = (row["seed"] == job["seed"] and row["path"] == f"clips/{job['id']}.wav"
                  and row["duration_s"] == job["duration_s"])
    except (OSError, ValueError, KeyError, TypeError):
        agrees = False
    if not agrees or not (clips / f"{job['id']}.wav").is_file():
        raise UserError(f"{row_file}: does not match this dataset's dataset.yaml (another seed, "
                        f"length or a missing WAV); use another --out folder or delete this one")
    return True


def _clean_stale_temporaries(clips: Path) -> None:
    """Temporary files of a run that died (we hold the lock, so no live run owns them)."""
    for stale in clips.glob(".*.part"):
        stale.unlink(missing_ok=True)


def _remove_if_nothing_made(out: Path, created: bool) -> None:
    """A run that failed before its first clip leaves nothing behind: no stray dataset.yaml."""
    clips = out / "clips"
    if clips.is_dir() and any(clips.glob("*.json")):
        return  # finished clips are kept for the resume
    (out / "dataset.yaml").unlink(missing_ok=True)
    if clips.is_dir():
        shutil.rmtree(clips, ignore_errors=True)
    if created:
        shutil.rmtree(out, ignore_errors=True)


def render_jobs(frames: list[Airframe], plan: list[dict], clips: Path, workers: int,
                desc: str, progress: bool | None = None, noise: NoiseMix | None = None,
                executor=None) -> None:
    """Render every clip of ``plan`` (``frames[i]`` for ``plan[i]``) whose row file is missing."""
    todo = [(f, job) for f, job in zip(frames, plan) if not row_done(clips, job)]
    bar = tqdm(total=len(plan), initial=len(plan) - len(todo), unit="clip", desc=desc,
               disable=progress_disabled(progress))
    with bar:
        if executor is not None:
            executor.render(todo, clips, bar.update, noise)
        elif workers == 1 or len(todo) <= 1:
            for frame, job in todo:
                _make_clip(frame, job, str(clips), noise)
                bar.update()
        else:
            with ProcessPoolExecutor(max_workers=workers, initializer=die_with_parent,
                                     initargs=(os.getpid(),)) as pool:
                done = pool.map(_make_clip, [f for f, _ in todo], [j for _, j in todo],
                                [str(clips)] * len(todo), [noise] * len(todo),
                                chunksize=_chunk(len(todo), workers))
                for _ in done:
                    bar.update()


def _chunk(clips: int, workers: int) -> int:
    """Clips per task: enough to keep the pool's hand-offs rare, few enough that the last
    tasks, which run while other workers have nothing left, are short."""
    return max(1, min(MAX_CHUNK, clips // (8 * workers)))


def _settings(frame: Airframe, clips_per_cell: dict, duration_s: float, seed: int) -> dict:
    return {"airframe": frame.to_dict(), "root_seed": seed, "clips_per_cell": clips_per_cell,
            "duration_s": duration_s, "conditions": list(clips_per_cell),
            "thrust_levels": list(THRUST_LEVELS), "sample_rate": frame.sample_rate}


def prepare_folder(out: Path, settings: dict) -> Path:
    """Create the folder, or check that the one there was started with the same settings."""
    clips = out / "clips"
    try:
        clips.mkdir(exist_ok=True)
        probe = clips / ".write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise UserError(f"{out}: cannot write the output folder: {exc.strerror or exc}") from None
    described = out / "dataset.yaml"
    if described.exists():
        before = parse_yaml(read_yaml_text(described), described) or {}
        if before.get("settings") != yaml.safe_load(yaml.safe_dump(settings)):
            raise UserError(f"{out}: holds a dataset made with other settings; "
                            "use another --out folder or delete this one")
    else:
        versions = {"propsim": __version__, "numpy": np.__version__,
                    "python": platform.python_version()}
        write_text(described, yaml_text({"settings": settings, "versions": versions}))
    return clips
