"""Labelled datasets per airframe: the dataset folder of docs/ARCHITECTURE.md, resumable and
worker-independent.

Each clip is written as ``clips/<id>.wav`` and then ``clips/<id>.json`` (its manifest row, the
recipe inside), both under temporary names first. A clip is done exactly when its row file
exists, so a run that is interrupted and started again renders only what is missing, and
``manifest.csv`` is written last, in a fixed order, from the row files.
"""

from __future__ import annotations

import json
import platform
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import yaml
from tqdm import tqdm

from propsim import __version__
from propsim.airframe import CONDITIONS, THRUST_LEVELS, Airframe
from propsim.io.audio import write_wav
from propsim.io.console import progress_disabled
from propsim.io.dataset_folder import generated_row, write_manifest
from propsim.io.errors import UserError
from propsim.io.files import write_json, write_text
from propsim.recipe import sample_recipe
from propsim.seeds import clip_seeds
from propsim.synth import mean_shaft_rpm, render


def cell_counts(clips_per_cell: int | dict) -> dict:
    """Clips per (condition, thrust) cell for each condition: one number for all, or a mapping."""
    counts = clips_per_cell if isinstance(clips_per_cell, dict) else dict.fromkeys(
        CONDITIONS, clips_per_cell)
    unknown = set(counts) - set(CONDITIONS)
    if unknown:
        raise UserError(f"clips-per-cell: unknown condition {sorted(unknown)[0]!r}; "
                        f"use {', '.join(CONDITIONS)}")
    counts = {c: counts.get(c, 0) for c in CONDITIONS}
    if any(not isinstance(n, int) or n < 0 for n in counts.values()) or not any(counts.values()):
        raise UserError("clips-per-cell: must be whole numbers, at least one above 0, "
                        f"got {counts}")
    return counts


def clip_plan(frame: Airframe, clips_per_cell: int | dict, duration_s: float,
              seed: int) -> list[dict]:
    """Every clip of the dataset, in manifest order, each with its own seed from the root seed."""
    counts = cell_counts(clips_per_cell)
    cells = [(c, t, k) for c in CONDITIONS for t in THRUST_LEVELS for k in range(counts[c])]
    return [{"id": f"{frame.name}_{c}_{t}_{k:04d}", "condition": c, "thrust": t,
             "seed": clip_seed, "duration_s": duration_s}
            for (c, t, k), clip_seed in zip(cells, clip_seeds(seed, len(cells)))]


def render_clip(frame: Airframe, condition: str, thrust: str, seed: int, duration_s: float,
                fault_onset_s=None, damaged_length_in=None) -> tuple[np.ndarray, dict]:
    """Samples and the sidecar of one clip: its recipe plus the mean rpm of each rotor."""
    recipe = sample_recipe(frame, condition, thrust, seed, duration_s, fault_onset_s,
                           damaged_length_in)
    return render(recipe), {**recipe, "rotor_rpm": mean_shaft_rpm(recipe)}


def rendered_job(frame: Airframe, job: dict) -> tuple[np.ndarray, dict]:
    """Samples and manifest row of one planned clip (a pure function of the job)."""
    samples, sidecar = render_clip(frame, job["condition"], job["thrust"], job["seed"],
                                   job["duration_s"])
    return samples, generated_row(sidecar, f"clips/{job['id']}.wav")


def write_clip(clips: Path, job: dict, samples: np.ndarray, row: dict, sample_rate: int) -> None:
    """The clip, then its row file: a clip is done exactly when its row file exists."""
    write_wav(clips / f"{job['id']}.wav", samples, sample_rate)
    write_json(clips / f"{job['id']}.json", row)


def _make_clip(frame: Airframe, job: dict, clips_dir: str) -> str:
    write_clip(Path(clips_dir), job, *rendered_job(frame, job), frame.sample_rate)
    return job["id"]


def generate(frame: Airframe, out: str | Path, clips_per_cell: int | dict = 20,
             duration_s: float = 6.0, seed: int = 0, workers: int = 1,
             progress: bool | None = None, executor=None) -> Path:
    """Write (or finish writing) the dataset folder ``out`` and return it.

    ``clips_per_cell`` is the number of clips per condition and thrust level, or a mapping from
    condition to that number (e.g. ``{"healthy": 2, "prop_a": 1, "prop_b": 1}`` for balanced
    healthy/faulty classes). ``executor``: None renders in this machine's processes
    (``workers`` of them); a ``propsim.executors.RayExecutor`` renders on Ray. The bytes are the
    same either way.
    """
    clips_per_cell = cell_counts(clips_per_cell)
    if not duration_s > 0:
        raise UserError(f"duration: must be greater than 0 seconds, got {duration_s}")
    if workers < 1:
        raise UserError(f"workers: must be at least 1, got {workers}")
    out = Path(out)
    clips = _prepare_folder(out, _settings(frame, clips_per_cell, duration_s, seed))
    plan = clip_plan(frame, clips_per_cell, duration_s, seed)
    todo = [job for job in plan if not (clips / f"{job['id']}.json").exists()]
    bar = tqdm(total=len(plan), initial=len(plan) - len(todo), unit="clip",
               desc=f"propsim {frame.name}", disable=progress_disabled(progress))
    with bar:
        if executor is not None:
            executor.render(frame, todo, clips, bar.update)
        elif workers == 1 or len(todo) <= 1:
            for job in todo:
                _make_clip(frame, job, str(clips))
                bar.update()
        else:
            with ProcessPoolExecutor(max_workers=workers) as pool:
                done = pool.map(_make_clip, [frame] * len(todo), todo, [str(clips)] * len(todo),
                                chunksize=max(1, len(todo) // (8 * workers)))
                for _ in done:
                    bar.update()
    rows = [json.loads((clips / f"{job['id']}.json").read_text()) for job in plan]
    write_manifest(out, rows, "generated")
    return out


def _settings(frame: Airframe, clips_per_cell: dict, duration_s: float, seed: int) -> dict:
    return {"airframe": frame.to_dict(), "root_seed": seed, "clips_per_cell": clips_per_cell,
            "duration_s": duration_s, "conditions": list(CONDITIONS),
            "thrust_levels": list(THRUST_LEVELS), "sample_rate": frame.sample_rate}


def _prepare_folder(out: Path, settings: dict) -> Path:
    """Create the folder, or check that the one there was started with the same settings."""
    clips = out / "clips"
    try:
        clips.mkdir(parents=True, exist_ok=True)
        probe = clips / ".write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise UserError(f"{out}: cannot write the output folder: {exc.strerror or exc}") from None
    described = out / "dataset.yaml"
    if described.exists():
        before = yaml.safe_load(described.read_text()) or {}
        if before.get("settings") != yaml.safe_load(yaml.safe_dump(settings)):
            raise UserError(f"{out}: holds a dataset made with other settings; "
                            "use another --out folder or delete this one")
    else:
        versions = {"propsim": __version__, "numpy": np.__version__,
                    "python": platform.python_version()}
        write_text(described, yaml.safe_dump({"settings": settings, "versions": versions},
                                             sort_keys=False))
    return clips
