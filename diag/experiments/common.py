"""What every experiment kind shares: stage lines, reused datasets, the fleet model, the
per-seed cache, statistics over seeds, the names of the model files a run writes, and the five
commands a user ran on healthy recordings before ``diag enroll`` (``diag import``, ``propsim
fit``, ``diag inject``, ``diag distract``, ``diag finetune``; docs/real_recordings.md), in
process: the real experiment's ``real`` and ``full`` models and the enrolment benchmark's
``five_commands`` row."""

from __future__ import annotations

import hashlib
import json
import sys
import time
from functools import lru_cache
from pathlib import Path

import numpy as np
import yaml

from diag.core.data import Dataset, load_dataset
from diag.core.train import TrainConfig, finetune_config, pretrain
from diag.recordings.distract import distract_dataset
from diag.recordings.importer import Settings, import_recordings
from diag.recordings.inject import inject_dataset
from propsim.datasets.airframe import Airframe, load_airframe
from propsim.datasets.dataset import generate
from propsim.datasets.noise_bank import DEFAULT_SNR_DB, NoiseMix, noise_mix
from propsim.io.dataset_folder import manifest_column
from propsim.io.drops import drops_line
from propsim.io.files import write_json
from propsim.listening.fit import fit_twin, write_twin
from propsim.listening.inject import recipe_signature_db

FLEET_MODEL = "propnet_fleet.pt"


def audible(data: Dataset, min_signature_db: float) -> Dataset:
    """The synthetic clips of ``data`` less the faults quieter than ``min_signature_db``
    against the same clip without the fault (``propsim.listening.inject.recipe_signature_db``): a
    label that nobody could hear says more than the audio does."""
    recipes = manifest_column(Path(data.name), "recipe")
    return data.subset(c for c in data.clips if c.label == "healthy"
                       or recipe_signature_db(json.loads(recipes[c.path])) >= min_signature_db)


def say(message: str) -> None:
    """A stage line on stderr: a long run shows where it is, even off a terminal."""
    print(f"diag run: {message}", file=sys.stderr, flush=True)


def generated(airframe, generation, data_dir: str | Path, workers: int, progress=None) -> Path:
    """The dataset of ``airframe`` (a path or an Airframe) made as ``generation`` says, in a
    folder of ``data_dir`` whose name says what is inside; reused when already there."""
    frame = airframe if isinstance(airframe, Airframe) else load_airframe(airframe)
    counts = generation.clips.as_counts()
    name = (f"{frame.name}_{generation.duration_s:g}s_h{counts['healthy']}a{counts['prop_a']}"
            f"b{counts['prop_b']}_seed{generation.seed}")
    return generate(frame, Path(data_dir) / name, counts, generation.duration_s,
                    generation.seed, workers, progress)


def pretrain_fleet(name: str, fleet: list, training, seed: int, run_dir: Path, key: str,
                   progress) -> Path:
    """propnet pretrained on the ``fleet`` datasets, once per experiment (its first seed): the
    one model a user would ship, which every seed then fine-tunes. Reused when the experiment
    is unchanged."""
    out = run_dir / "models" / FLEET_MODEL
    stamp, key = out.with_suffix(".key"), f"{key}-seed{seed}"
    if out.exists() and stamp.exists() and stamp.read_text() == key:
        return out
    out.parent.mkdir(parents=True, exist_ok=True)
    say(f"{name}: pretraining propnet on {len(fleet)} fleet airframes")
    pretrain(fleet, out, TrainConfig(
        model="propnet", epochs=training.pretrain_epochs, seed=seed, window_s=training.window_s,
        batch_size=training.batch_size, progress=progress))
    stamp.write_text(key)
    return out


def settings_key(relevant: dict) -> str:
    """A short hash of the settings that shape a seed's results: the name of its cache."""
    return hashlib.sha256(json.dumps(relevant, sort_keys=True).encode()).hexdigest()[:16]


def cached_seed(name: str, seed: int, run_dir: Path, key: str, what: str, compute,
                part: str = "") -> dict:
    """A seed's result: from ``run_dir/seeds/seed<N>.json`` when it was made with the same
    experiment ``key``, else ``compute()`` (timed) and saved there, so that an interrupted run
    loses one seed at most. A seed made of several parts saves each as
    ``seed<N>_<part>.json``, and loses one part at most."""
    saved = run_dir / "seeds" / f"seed{seed}{'_' + part if part else ''}.json"
    label = f"seed {seed}" + (f" {part}" if part else "")
    if saved.exists():
        result = json.loads(saved.read_text())
        if result.get("experiment_key") == key:
            say(f"{name}: {label} already done ({saved})")
            return result
    say(f"{name}: {label}: {what}")
    started = time.perf_counter()
    result = {"seed": seed, "experiment_key": key, **compute()}
    result["wall_s"] = round(time.perf_counter() - started, 1)
    write_json(saved, result)
    return result


def mean_defined(values) -> float | None:
    """The mean of the values that are not None; None when none is (a figure a drone, seed or
    slice could not give is left out of the mean, not counted as 0)."""
    values = [v for v in values if v is not None]
    return float(np.mean(values)) if values else None


def seed_stats(values) -> dict | None:
    """Mean, spread, extremes and count of one figure over seeds (None entries left out)."""
    values = [v for v in values if v is not None]
    if not values:
        return None
    return {"mean": float(np.mean(values)), "std": float(np.std(values)),
            "min": float(np.min(values)), "max": float(np.max(values)), "n": len(values)}


def models_made(run_dir: str | Path) -> list[str]:
    """Every model file under ``run_dir``, as sorted paths relative to it: the ``models`` key of
    each experiment's metrics.json, so a user finds what a run wrote without knowing its
    layout (a run moved elsewhere keeps valid entries)."""
    run_dir = Path(run_dir)
    return sorted(p.relative_to(run_dir).as_posix() for p in run_dir.rglob("*.pt"))


def tuned_model_name(pipeline: str, shots: int) -> str:
    """The file a pipeline fine-tuned on ``shots`` target clips per class is saved as."""
    return f"{pipeline}_B_{shots}shots.pt"


def report_headline(report_text: str) -> str:
    """What ``diag run`` prints at the end: the report's first table and its Targets list, so
    a console or log shows the figures and verdicts, not only where the report went."""
    lines = report_text.splitlines()
    table_start = next((i for i, line in enumerate(lines) if line.startswith("|")), None)
    table = []
    if table_start is not None:
        for line in lines[table_start:]:
            if not line.startswith("|"):
                break
            if not set(line) <= set("|-: "):  # the markdown rule under the header
                table.append(line)
    targets, inside = [], False
    for line in lines:
        if line.startswith("## "):
            inside = line.startswith("## Targets")
        elif inside and line.startswith("- "):
            targets.append(line)
    return "\n".join(table + ([""] if table and targets else []) + targets)


# -- the five commands, in process ---------------------------------------------------------------

def imported(files: list[Path], out: Path, clip_seconds: float = 60.0) -> Dataset:
    """``diag import FILES --label healthy --clip-seconds S``: the user's healthy recordings as
    a dataset folder (60 s: a clip of about 1 s is one clip)."""
    data = reused(out, lambda: import_recordings(
        [str(f) for f in files], out, Settings(clip_seconds=clip_seconds, label="healthy")))
    say_drops(out, "recordings")
    return data


def fitted_twin(recordings: list[Path], base: Airframe, out: Path, seed: int,
                name: str) -> Airframe:
    """``propsim fit RECORDINGS --base BASE``: the twin airframe fitted to the healthy
    recordings, written to ``out`` (reused when there)."""
    if not out.exists():
        write_twin(fit_twin(recordings, base, seed=seed, name=name), out)
    return load_airframe(out)


def injected(data: Dataset, twin: Airframe, out: Path, per_clip: int, seed: int,
             min_signature_db: float | None = None) -> Dataset:
    """``diag inject``: broken blades of ``twin`` added to every healthy clip at the rpm heard."""
    made = reused(out, lambda: inject_dataset(data, twin, out, per_clip, seed,
                                              min_signature_db=min_signature_db))
    say_drops(out, "healthy clips to inject into")
    return made


def distracted(data: Dataset, out: Path, per_clip: int, seed: int,
               noise: NoiseMix | None = None) -> Dataset:
    """``diag distract``: copies of ``data`` with a synthetic distractor added, or with a file
    of ``noise``."""
    return reused(out, lambda: distract_dataset(data, out, per_clip, seed, noise=noise))


def user_training_sets(train: Dataset, twin: Airframe, out: Path, seed: int,
                       injected_per_clip: int, min_signature_db: float | None,
                       distracted_per_clip: int, noise: NoiseMix | None) -> list[Dataset]:
    """What ``diag finetune`` is given on the user's path (the real experiment's ``real``
    model): the healthy clips, the faults injected into them (quieter ones than
    ``min_signature_db`` left out), and both again with sounds that are not the drone added
    (``distracted_per_clip`` copies of each healthy clip, one of each fault). Each folder under
    ``out`` is reused when already there."""
    faults = injected(train, twin, out / "injected_train", injected_per_clip, seed,
                      min_signature_db)
    return [train, faults,
            distracted(train, out / "distracted_train", distracted_per_clip, seed, noise),
            distracted(faults, out / "distracted_injected", 1, seed + 1, noise)]


def user_tune_config(seed: int, epochs: int, window_s: float = 1.0,
                     progress: bool | None = None) -> TrainConfig:
    """``diag finetune`` on the user's clips: the whole model tuned, its head kept, every epoch
    run (a few real clips leave too few to choose an epoch by), each a few hundred crops."""
    return finetune_config(seed=seed, epochs=epochs, new_head=False, body_lr_scale=1.0,
                           val_fraction=0.0, min_epoch_clips=256, window_s=window_s,
                           progress=progress)


@lru_cache(maxsize=8)
def distractor_noise(spec: str, snr_db: tuple = DEFAULT_SNR_DB) -> NoiseMix | None:
    """What ``diag distract`` adds on the user's path: the noise bank ``spec`` at ``snr_db``, or
    for "" its own synthetic distractors (None); loaded once per run, so a bank that falls
    back to the synthetic distractors says so once, not once per seed or drone."""
    return noise_mix(spec, snr_db) if spec else None


def say_drops(folder: Path, what: str) -> None:
    """One stage line for what a made folder left out (each file is in its dataset.yaml)."""
    made = yaml.safe_load((folder / "dataset.yaml").read_text()) or {}
    skipped = [(d["file"], d["reason"]) for d in made.get("skipped", [])]
    if "drops" in made:  # diag inject: faults are drawn per healthy clip
        total = made["drops"]["faults_drawn"] // max(made["settings"]["per_clip"], 1)
    else:  # diag import: files
        total = made.get("files_used", 0) + len(skipped)
    line = drops_line(skipped, total, what, str(folder / "dataset.yaml"))
    if line:
        say(f"{folder.name}: {line}")


def reused(out: Path, make) -> Dataset:
    """The dataset folder ``out``, made by ``make()`` unless a finished one is there (a
    dataset folder is renamed into place whole, so a manifest means it is complete)."""
    if not (out / "manifest.csv").exists():
        make()
    return load_dataset(out)
