"""The dataset folder: the one format every maker of data writes and every reader reads.

A dataset folder holds ``manifest.csv`` (one row per clip; ``path`` relative to the folder and
``label``, ``healthy`` or ``faulty``, are the only required columns), the clips themselves
(usually under ``clips/``) and ``dataset.yaml`` (how the folder was made). Each kind of maker
adds its own columns; they are all listed here, so the format lives in one place
(docs/ARCHITECTURE.md describes it).
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from propsim.io.errors import UserError
from propsim.io.files import shown_at, shown_text, umask, unescape_cell, write_csv
from propsim.io.lock import exclusive_lock

REQUIRED = ("path", "label")
# Columns every kind shares after the required ones.
_COMMON = ["path", "label", "condition", "evidence", "airframe"]
COLUMNS = {
    # propsim generate: one synthetic clip per row, its whole recipe inside.
    "generated": _COMMON + ["thrust", "duration_s", "sample_rate", "faulty_rotor", "rpm", "seed",
                            "damaged_length_in", "severity", "fault_onset_s", "snr_db",
                            "room_rt60_s", "noise_file", "noise_snr_db", "rotor_rpm", "recipe"],
    # diag import: clips cut from real recordings.
    "imported": _COMMON + ["faulty_rotor", "duration_s", "sample_rate", "source_file",
                           "source_rate", "start_s"],
    # diag inject: a broken rotor's tones added to a real healthy clip.
    "injected": _COMMON + ["faulty_rotor", "duration_s", "sample_rate", "source_file",
                           "heard_rpm", "tone_db", "signature_db", "injection"],
    # diag distract: other sounds added to a copy of a clip, label kept.
    "distracted": _COMMON + ["duration_s", "sample_rate", "source_file", "distractor"],
}
# diag stream-windows: generated rows plus where the window sits in its longer excerpt.
COLUMNS["stream_windows"] = COLUMNS["generated"] + ["excerpt_start_s"]


def generated_row(sidecar: dict, path: str) -> dict:
    """The manifest row of a synthetic clip from its sidecar (recipe plus ``rotor_rpm``)."""
    fault = sidecar["fault"]
    return {
        "path": path, "label": "healthy" if fault is None else "faulty",
        "condition": sidecar["condition"], "evidence": "synthetic", "airframe": sidecar["airframe"],
        "thrust": sidecar["thrust"], "duration_s": sidecar["duration_s"],
        "sample_rate": sidecar["sample_rate"],
        "faulty_rotor": "" if fault is None else fault["rotor"],
        "rpm": round(float(np.mean(sidecar["rotor_rpm"])), 2), "seed": sidecar["seed"],
        "damaged_length_in": "" if fault is None else fault["length_in"],
        "severity": "" if fault is None else round(_severity(fault, sidecar["diameter_in"]), 4),
        "fault_onset_s": "" if fault is None or fault["onset_s"] is None else fault["onset_s"],
        "snr_db": round(sidecar["snr_db"], 3),
        "room_rt60_s": "" if sidecar["room"] is None else round(sidecar["room"]["rt60_s"], 4),
        **_noise_columns(sidecar.get("noise_mix")),
        "rotor_rpm": json.dumps([round(r, 3) for r in sidecar["rotor_rpm"]]),
        "recipe": json.dumps({k: v for k, v in sidecar.items() if k != "rotor_rpm"}),
    }


def _noise_columns(step: dict | None) -> dict:
    """Which noise a clip was mixed with (propsim/datasets/noise_bank.py), and at what SNR."""
    if step is None:
        return {"noise_file": "", "noise_snr_db": ""}
    return {"noise_file": step.get("file", step["bank"]), "noise_snr_db": round(step["snr_db"], 3)}


def _severity(fault: dict, diameter_in: float) -> float:
    """How bad the damage is: a kind's own severity (propsim/physics/damage.py), or for the paper's
    blade broken short, the fraction of its radius gone."""
    if "severity" in fault:
        return fault["severity"]
    return 1 - min(fault["blade_radii_in"]) / (diameter_in / 2)


def write_manifest(folder: Path, rows: list[dict], kind: str) -> None:
    """``folder/manifest.csv`` with the columns of ``kind`` (a key of ``COLUMNS``)."""
    write_csv(Path(folder) / "manifest.csv", rows, COLUMNS[kind])


def manifest_path(folder: str | Path) -> Path:
    """The manifest of a dataset folder (or the manifest path itself)."""
    folder = Path(folder)
    return folder if folder.suffix == ".csv" else folder / "manifest.csv"


def read_manifest(manifest: Path) -> tuple[list[dict], list[str]]:
    """(rows, header) of a manifest, which must have ``path`` and ``label`` columns."""
    if not Path(manifest).is_file():
        raise UserError(f"{manifest}: no such manifest; a dataset folder holds manifest.csv")
    return read_table(manifest, REQUIRED, "manifest")


def read_table(path: Path, required: tuple, what: str) -> tuple[list[dict], list[str]]:
    """(rows, header) of a CSV table with the ``required`` columns; header cells stripped."""
    try:
        # utf-8-sig: Excel starts its CSV files with a byte-order mark.
        with open(path, newline="", encoding="utf-8-sig") as handle:
            if "\0" in handle.read():
                raise UserError(f"{path}: cannot read the {what}: it holds NUL bytes, so it is "
                                f"not a text table")
            handle.seek(0)
            reader = csv.DictReader(handle)
            header = [h.strip() for h in (reader.fieldnames or [])]
            reader.fieldnames = header
            rows = [{k: unescape_cell(v) for k, v in row.items()} for row in reader]
    except OSError as exc:
        raise UserError(f"{path}: cannot read the {what}: {exc.strerror or exc}") from None
    except (UnicodeDecodeError, csv.Error) as exc:
        raise UserError(f"{path}: cannot read the {what}: {exc}") from None
    missing = [c for c in required if c not in header]
    if missing:
        raise UserError(f"{path}: {what} has no {' or '.join(missing)} column "
                        f"(found: {', '.join(header) or 'nothing'})")
    return rows, header


def manifest_column(folder: Path, name: str) -> dict:
    """One manifest column of a dataset folder, by absolute clip path."""
    manifest = manifest_path(folder)
    rows, _ = read_manifest(manifest)
    return {clip_path(manifest.parent, row.get("path") or "", line, manifest): row[name]
            for line, row in enumerate(rows, start=2)}


def clip_path(root: Path, path: str, line: int, manifest: Path) -> Path:
    """The absolute file of a manifest row's ``path``, which must lie inside the dataset folder
    (a manifest never reaches outside it: not by ``..``, an absolute path or a link)."""
    if "\0" in path:
        raise UserError(f"{manifest}, line {line}: path holds a NUL byte")
    root = Path(root).resolve()
    resolved = (root / path).resolve()
    if not resolved.is_relative_to(root) or resolved == root:
        raise UserError(f"{manifest}, line {line}: path {path!r} leads outside the dataset "
                        f"folder {root}; paths are relative to it and stay inside")
    return resolved


@contextmanager
def new_dataset_folder(out: Path):
    """Yield an empty staging folder (with ``clips/``) beside ``out`` to build a dataset in;
    when the block ends without an error it replaces ``out``, else it is removed: ``out`` is
    either the whole dataset or absent (or empty, as it was). An ``out`` that holds files is
    refused. The empty ``out`` itself is what is locked while the dataset is made."""
    out = Path(out)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise UserError(f"{out}: already exists and is not empty; use another --out folder")
    created = not out.exists()
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"{out}: cannot write the output folder: {exc.strerror or exc}") from None
    try:
        with exclusive_lock(out, str(out)):
            _remove_stale_staging(out)
            with _staged(out) as staging:
                yield staging
    except BaseException:
        if created and out.is_dir() and not any(out.iterdir()):
            out.rmdir()  # what this run made and could not fill goes again
        raise


def _remove_stale_staging(out: Path) -> None:
    """Staging folders of runs that died (the lock is ours, so none of them is alive)."""
    for stale in out.parent.glob(f".{out.name}.*.part"):
        if stale.is_dir():
            shutil.rmtree(stale, ignore_errors=True)


@contextmanager
def _staged(out: Path):
    try:
        staging = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.", suffix=".part"))
        staging.chmod(0o777 & ~umask())  # mkdtemp makes it private; the dataset is not
    except OSError as exc:
        raise UserError(f"{out}: cannot write the output folder: {exc.strerror or exc}") from None
    try:
        (staging / "clips").mkdir()
        yield staging
        os.replace(staging, out)  # over the empty, locked ``out``: one atomic step
    except OSError as exc:  # a full disk: named where the user will look, not in staging
        raise shown_at(exc, staging, out) from None
    except UserError as exc:
        if str(staging) not in str(exc):
            raise
        raise UserError(shown_text(str(exc), staging, out)) from None
    finally:
        shutil.rmtree(staging, ignore_errors=True)
