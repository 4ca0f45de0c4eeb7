"""`diag run` on a ``kind: real`` experiment: the real-recordings path, measured.

Per seed: the drone's clips are split by recording (clips of one recording never sit on both
sides), at most ``train_clips`` of them are the user's clips, the rest are held out. A twin is
fitted to the user's clips (``propsim.listening.fit``), faults are injected into them
(``propsim.listening.inject``), and the fleet-pretrained propnet is fine-tuned on all three kinds of
evidence. Four models are scored on the same held-out sets:

- ``naive``: the fleet-pretrained model as shipped (no twin, no real clip);
- ``twin``: fine-tuned on the twin's clips alone, all of them;
- ``real``: fine-tuned on the real clips and the faults injected into them, each also with
  sounds that are not the drone added (``propsim.physics.distractor``, or files of the
  ``train_noise`` bank), no twin;
- ``full``: all of ``real`` and the twin's clips, less the twin's faults that are quieter
  than ``min_signature_db`` against the same clip without the fault.

False alarms are counted on the held-out clips of the drone (raw, those the dataset authors
mixed with other noise, and with ``test_noise`` the raw ones mixed with that bank) and on every
clip of the drones never heard; detections on
faults injected into held-out clips and on a fresh set of twin clips. A finished seed is saved
and skipped by a rerun, as in ``diag.experiments.paper.run``.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from diag.core.data import Dataset, load_dataset
from diag.core.model_file import LoadedModel, load_model
from diag.core.models import clip_probabilities
from diag.core.train import FeatureCache, finetune_all
from diag.experiments.common import (
    audible,
    cached_seed,
    distracted,
    distractor_noise,
    fitted_twin,
    generated,
    imported,
    injected,
    models_made,
    pretrain_fleet,
    say,
    seed_stats,
    settings_key,
    user_training_sets,
    user_tune_config,
)
from diag.experiments.config import Generation
from diag.experiments.real.config import RealExperiment, load_real_experiment
from diag.recordings.importer import audio_files
from propsim.datasets.airframe import load_airframe
from propsim.io.dataset_folder import manifest_column
from propsim.io.files import write_json
from propsim.io.lock import exclusive_lock
from propsim.listening.inject import AUDIBLE_SIGNATURE_DB

PIPELINES = ("naive", "twin", "real", "full")
TARGET_FALSE_ALARMS, TARGET_DETECTION = 0.02, 0.95  # our targets for the full pipeline


def run_real(path: str | Path, recordings: str | Path | None = None,
             progress: bool | None = None) -> Path | None:
    """Run the experiment; None (after one message) when its recordings are not there."""
    exp = load_real_experiment(path)
    root = exp.recordings_root(recordings)
    drone = root / exp.recordings.drone.folder
    if not drone.is_dir():
        say(f"{exp.name}: skipped: no recordings at {drone} (give --recordings PATH or set "
            f"PROPDIAG_REALDATA)")
        return None
    started = time.perf_counter()
    # a bad noise folder or SNR range fails here, before anything is generated or trained
    distractor_noise(exp.train_noise, exp.train_noise_snr_db)
    distractor_noise(exp.test_noise, exp.test_noise_snr_db)
    run_dir = Path(exp.runs_dir) / exp.name
    (run_dir / "seeds").mkdir(parents=True, exist_ok=True)
    with exclusive_lock(run_dir, str(run_dir)):  # one writer per run folder
        key = _key(exp)
        say(f"{exp.name}: generating or reusing the fleet's datasets in {exp.data_dir}/")
        fleet = [generated(f, exp.fleet_data, exp.data_dir, exp.workers, progress)
                 for f in exp.fleet]
        pretrained = pretrain_fleet(exp.name, fleet, exp.training, exp.seeds[0], run_dir,
                                    _fleet_key(exp), progress)
        others = {d.folder: imported(audio_files(root / d.folder), run_dir / "data" /
                                      d.folder.replace("/", "_")) for d in exp.recordings.others}
        seeds = [_seed_result(exp, drone, others, pretrained, seed, run_dir, key, progress)
                 for seed in exp.seeds]
        summary = summarise(exp, seeds, time.perf_counter() - started)
        summary["models"] = models_made(run_dir)
        write_json(run_dir / "metrics.json", summary)
        from diag.experiments.real.report import write_real_report
        write_real_report(exp, summary, run_dir)
        say(f"{exp.name}: done in {summary['wall_s']:.0f} s")
        return run_dir


def split_by_recording(files: list[Path], n: int, separator: str, seed: int):
    """(at most ``n`` clips, one per recording drawn at random; every clip of the recordings
    not drawn). Clips of a drawn recording that are not picked are used nowhere."""
    recordings: dict = {}
    for f in files:
        recordings.setdefault(f.name.split(separator)[0], []).append(f)
    names = sorted(recordings)
    rng = np.random.default_rng(seed)
    chosen = [names[i] for i in rng.permutation(len(names))[:n]]
    train = sorted(recordings[r][int(rng.integers(len(recordings[r])))] for r in chosen)
    held = sorted(f for r in names if r not in chosen for f in recordings[r])
    return train, held


def run_real_seed(exp: RealExperiment, drone: Path, others: dict, pretrained: Path, seed: int,
                  out: Path, progress=None) -> dict:
    """One split: the user's clips and what is made from them, three fine-tunings, scores."""
    rec = exp.recordings
    train_files, held_files = split_by_recording(audio_files(drone), rec.train_clips,
                                                 rec.recording_separator, seed)
    data = _seed_data(exp, drone, train_files, held_files, seed, out, progress)
    models = {"naive": pretrained}
    tune = user_tune_config(seed, exp.training.finetune_epochs, exp.training.window_s, progress)
    real = data["user"]  # diag import, inject and distract's folders, as diag finetune takes them
    for name, parts in (("twin", [data["twin_all"]]), ("real", real),
                        ("full", [*real, data["twin_train"]])):
        models[name] = out / f"propnet_{name}.pt"
        if not models[name].exists():
            finetune_all(pretrained, parts, models[name], tune)
    sets = _held_out_sets(data, others, rec, out)
    # one spectrogram per clip for all four models (they share the fleet model's features)
    cache = FeatureCache(load_model(pretrained).features, progress)
    scores = {name: {s: flagged(load_model(model, cache.settings), d, cache)
                     for s, d in sets.items() if len(d)} for name, model in models.items()}
    twin_train = data["twin_train"].clips
    return {"scores": scores, "train_clips": [str(f.name) for f in train_files],
            "trained_on": {"injected_faults": len(data["user"][1]),
                           "twin_faults": sum(c.label == "faulty" for c in twin_train),
                           "twin_healthy": sum(c.label == "healthy" for c in twin_train)},
            "n": {s: len(d) for s, d in sets.items()}, "twin": str(out / "twin.yaml")}


def _seed_data(exp: RealExperiment, drone: Path, train_files, held_files, seed: int, out: Path,
               progress) -> dict:
    """The user's clips, the held-out ones, the twin and its clips, the injected and the
    distracted clips; each folder under ``out`` is reused when already there."""
    rec = exp.recordings
    train = imported(train_files, out / "real_train")
    held = imported(held_files, out / "real_held")
    twin = fitted_twin([c.path for c in _raw(train, rec).clips or train.clips],
                       load_airframe(exp.base), out / "twin.yaml", seed, f"{drone.name}_twin")
    g = exp.twin_data
    twin_all = load_dataset(generated(twin, g, out, exp.workers, progress))
    return {
        "held": held, "twin_all": twin_all,
        # the user's clips, the faults injected into them, and both with sounds that are not
        # the drone added
        "user": user_training_sets(train, twin, out, seed, exp.injected_per_clip,
                                   exp.min_signature_db, exp.distracted_per_clip,
                                   distractor_noise(exp.train_noise, exp.train_noise_snr_db)),
        "twin_train": audible(twin_all, exp.min_signature_db),
        "twin_test": load_dataset(generated(twin, Generation(g.clips, g.duration_s,
                                                             g.seed + 7919),
                                            out, exp.workers, progress)),
        "injected_held": injected(_raw(held, rec), twin, out / "injected_held", 2, seed + 7919),
        "held_noise": (distracted(_raw(held, rec), out / "held_noise", 1, seed + 104729,
                                  distractor_noise(exp.test_noise, exp.test_noise_snr_db))
                       if exp.test_noise else None)}


def _held_out_sets(data: dict, others: dict, rec, out: Path) -> dict:
    """Every set the models are scored on, by name (real_report.SETS says what each is)."""
    condition = lambda d, c: d.subset(x for x in d.clips if x.condition == c)  # noqa: E731
    held, injected, twin_test = data["held"], data["injected_held"], data["twin_test"]
    loud = _signatures(out / "injected_held")
    return {"held_raw": _raw(held, rec),
            "held_augmented": held.subset(c for c in held.clips if _augmented(c, rec)),
            **({"held_noise": data["held_noise"]} if data["held_noise"] is not None else {}),
            **{f"other_{Path(k).name}": d for k, d in others.items()},
            "twin_healthy": condition(twin_test, "healthy"),
            "injected_audible": injected.subset(
                c for c in injected.clips if loud[c.path] >= AUDIBLE_SIGNATURE_DB),
            "injected_prop_a": condition(injected, "prop_a"),
            "injected_prop_b": condition(injected, "prop_b"),
            "twin_prop_a": condition(twin_test, "prop_a"),
            "twin_prop_b": condition(twin_test, "prop_b")}


def flagged(loaded: LoadedModel, dataset: Dataset, cache: FeatureCache) -> float:
    """Fraction of the clips the model calls faulty: false alarms on healthy clips,
    detections on faulty ones."""
    probs = clip_probabilities(loaded.model, cache.specs(dataset))
    return float(np.mean((probs.argmax(dim=1) != loaded.classes.index("healthy")).numpy()))


def summarise(exp: RealExperiment, seeds: list[dict], wall_s: float) -> dict:
    sets = list(seeds[0]["scores"]["full"])
    table = {p: {s: seed_stats([r["scores"][p].get(s) for r in seeds]) for s in sets}
             for p in PIPELINES}
    return {"experiment": exp.name, "seeds": list(exp.seeds), "flagged": table,
            "n": seeds[0]["n"], "wall_s": round(wall_s, 1), "config": exp.to_dict(),
            "targets": {"false_alarms": TARGET_FALSE_ALARMS, "detection": TARGET_DETECTION}}


def _seed_result(exp, drone, others, pretrained, seed, run_dir, key, progress) -> dict:
    def compute() -> dict:
        out = run_dir / "seeds" / f"seed{seed}"
        out.mkdir(parents=True, exist_ok=True)
        return run_real_seed(exp, drone, others, pretrained, seed, out, progress)

    return cached_seed(exp.name, seed, run_dir, key, "twin, injected faults, fine-tuning, scoring",
                       compute)


def _signatures(folder: Path) -> dict:
    """signature_db of every clip of an injected dataset, by clip path."""
    return {path: float(value) for path, value in manifest_column(folder, "signature_db").items()}


def _raw(data: Dataset, rec) -> Dataset:
    return data.subset(c for c in data.clips if not _augmented(c, rec))


def _augmented(clip, rec) -> bool:
    """Was the clip mixed with other noise by the dataset's authors? (Its name says so; the
    importer keeps the file's stem after a running number.)"""
    return clip.path.name.split("_", 1)[1].startswith(rec.augmented_prefix)


def _key(exp: RealExperiment) -> str:
    """Changes whenever anything that shapes a seed's results changes (not the seed list, not
    where the recordings are)."""
    relevant = {k: v for k, v in exp.to_dict().items()
                if k not in ("description", "seeds", "source_file", "runs_dir", "workers")}
    relevant["recordings"] = {k: v for k, v in relevant["recordings"].items() if k != "root"}
    relevant["base"] = Path(exp.base).stem  # the checkout may move
    relevant["fleet"] = [Path(f).stem for f in exp.fleet]
    return settings_key(relevant)


def _fleet_key(exp: RealExperiment) -> str:
    """What shapes the fleet model alone: tuning the rest of the experiment keeps it."""
    d = exp.to_dict()
    training = {k: v for k, v in d["training"].items() if k != "finetune_epochs"}
    return settings_key({"fleet": [Path(f).stem for f in d["fleet"]],
                         "fleet_data": d["fleet_data"], "training": training})
