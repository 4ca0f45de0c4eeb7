"""`diag inject`: faulty stand-ins made from the healthy clips of a real dataset.

Each healthy clip gives ``per_clip`` faulty clips: ``propsim.listening.inject`` adds one damaged
rotor (``faults`` taken in turn: by default prop_a and prop_b, the broken blades of ``airframe``;
any of propsim's damage kinds at a severity drawn from its range) at the rpm heard in that clip.
The rows say ``evidence: injected`` and name the clip they came from, so that nobody mistakes
them for recorded breaks, and a split can keep a clip and its injected copies on one side.
Clips with no audible blade-pass tone are listed and skipped. The folder is built under a
temporary name and renamed into place, like ``diag import``.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from tqdm import tqdm

from diag.core.data import Dataset, load_dataset
from propsim.datasets.airframe import Airframe
from propsim.datasets.seeds import clip_seeds
from propsim.io.audio import load_audio, write_wav
from propsim.io.console import progress_disabled
from propsim.io.dataset_folder import new_dataset_folder, write_manifest
from propsim.io.errors import UserError
from propsim.io.files import write_text, yaml_text
from propsim.listening.inject import draw_injection, inject
from propsim.physics.damage import PAPER_FAULTS


def inject_dataset(data: Dataset | str | Path, frame: Airframe, out: str | Path,
                   per_clip: int = 2, seed: int = 0, faults: Sequence[str] = PAPER_FAULTS,
                   min_signature_db: float | None = None, progress: bool | None = None,
                   log=None) -> Dataset:
    """Write the injected dataset ``out`` from the healthy clips of ``data``; return it.

    With ``min_signature_db``, a fault quieter than that against the clip's own noise
    (``propsim.listening.inject.signature_db``) is left out: a training label on a fault nobody
    could hear teaches the model noise. What was left out, and why, is counted in ``dataset.yaml``
    (``drops``); ``log``, if given, also gets a line per skipped clip.
    """
    data = data if isinstance(data, Dataset) else load_dataset(data)
    healthy = [c for c in data.clips if c.label == "healthy"]
    if not healthy:
        raise UserError(f"{data.name}: no healthy clips to inject faults into")
    if per_clip < 1:
        raise UserError(f"per-clip: must be at least 1, got {per_clip}")
    seeds = clip_seeds(seed, len(healthy) * per_clip)
    rows, skipped, quiet = [], [], 0
    with new_dataset_folder(Path(out)) as staging:
        for i, clip in enumerate(tqdm(healthy, desc="inject", unit="clip",
                                      disable=progress_disabled(progress))):
            drawn = [draw_injection(frame, faults[n % len(faults)], np.random.default_rng(
                seeds[n])) for n in range(i * per_clip, (i + 1) * per_clip)]
            try:
                made = _faulty_copies(clip, drawn, frame.sample_rate, min_signature_db)
            except UserError as exc:
                skipped.append((str(clip.path), str(exc)))
                if log is not None:
                    print(f"diag inject: skipped {clip.path}: {exc}", file=log)
                continue
            quiet += per_clip - len(made)
            for k, (injection, faulty, heard) in made:
                name = (f"clips/{i * per_clip + k:05d}_{injection['condition']}_"
                        f"{clip.path.stem[:60]}.wav")
                write_wav(staging / name, faulty, frame.sample_rate)
                rows.append(_row(name, clip, injection, heard, len(faulty), frame.sample_rate))
        if not rows:
            raise UserError(f"{data.name}: no faulty clip made ({len(skipped)} clips had no "
                            f"blade-pass tone; the faults of the others were quieter than "
                            f"{min_signature_db} dB)")
        write_manifest(staging, rows, "injected")
        write_text(staging / "dataset.yaml", _description(
            data, frame, {"per_clip": per_clip, "seed": seed,
                          "min_signature_db": min_signature_db}, rows, skipped, quiet))
    return load_dataset(out)


def _faulty_copies(clip, drawn: list, fs: int, min_signature_db: float | None) -> list:
    """(index, (injection, samples, heard)) of each drawn fault loud enough to keep; raises
    UserError when the clip has no blade-pass tone to put a fault at."""
    samples = load_audio(clip.path, fs)
    made = [(k, (injection, *inject(samples, fs, injection))) for k, injection in
            enumerate(drawn)]
    return [(k, copy) for k, copy in made
            if min_signature_db is None or copy[2]["signature_db"] >= min_signature_db]


def _row(name: str, clip, injection: dict, heard: dict, n: int, fs: int) -> dict:
    return {"path": name, "label": "faulty", "condition": injection["condition"],
            "evidence": "injected", "airframe": clip.airframe or "", "faulty_rotor": "",
            "duration_s": round(n / fs, 6), "sample_rate": fs, "source_file": str(clip.path),
            **heard, "injection": json.dumps(injection, separators=(",", ":"))}


def _description(data: Dataset, frame: Airframe, settings: dict, rows: list,
                 skipped: list, quiet: int) -> str:
    """dataset.yaml: how the folder was made (no timestamps: same input, same bytes)."""
    drawn = len(rows) + quiet + len(skipped) * settings["per_clip"]
    counts = {}
    for row in rows:
        counts[row["condition"]] = counts.get(row["condition"], 0) + 1
    return yaml_text({
        "made_by": "diag inject",
        "evidence": "injected: real healthy clips with a simulated damaged rotor added",
        "settings": {"source": data.name, **settings, "airframe": frame.to_dict()},
        "clips": len(rows), "clips_by_condition": dict(sorted(counts.items())),
        "skipped": [{"file": f, "reason": r} for f, r in skipped],
        "drops": {"faults_drawn": drawn, "faults_made": len(rows),
                  "faults_on_clips_skipped": len(skipped) * settings["per_clip"],
                  "faults_below_min_signature_db": quiet},
    })
