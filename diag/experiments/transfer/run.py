"""`diag run transfer`: pretrain on a randomised fleet mixed with real noise, then test on
held-out airframes outdoors, at low SNR, with real noise never heard (ESC-50 fold 4).

Stages: generate (or reuse) the fleet and, per held-out airframe, a pool of the user's clips
(train noise) and a test set (test noise), each with its own seed, so no recording sits on both
sides; pretrain each of ``networks`` (propnet and paper_cnn unless told) on the fleet once;
then per seed and airframe a learning curve over K shots per class for each network
(fine-tuned from the fleet) and the classical
shaft-order baseline (fitted on the fleet plus the shots), and each method's ceiling, trained
on the airframe's whole pool alone (``ceiling.py``). Every result is scored on the whole test
set and on its slices: SNR bands, and the faults one could hear apart from the buried ones
(``slices.py``, ``scoring.py``). With ``protocol.leave_one_out`` the curve again from the fleet
plus the other targets' pools (``leave_one_out.py``). Each finished seed is kept in
``runs/<name>/seeds/``; a rerun carries on. The summary is ``summary.py``'s.
"""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import yaml

from diag.core.baseline import dataset_features, fit_baseline, order_grid
from diag.core.data import CLASS_SETS, Dataset, load_dataset, load_datasets, split_counts
from diag.core.train import TrainConfig, finetune, finetune_config, pretrain
from diag.experiments.common import cached_seed, say, settings_key
from diag.experiments.transfer.ceiling import CEILING, ceiling_scores
from diag.experiments.transfer.config import (
    DEFAULT_NETWORKS,
    TransferExperiment,
    load_transfer_experiment,
)
from diag.experiments.transfer.leave_one_out import FLEET, left_out, pretraining_sets
from diag.experiments.transfer.scoring import network_probabilities, scored
from diag.experiments.transfer.slices import AUDIBLE, SlicedTest, SnrBands, sliced_test_folder
from diag.experiments.transfer.summary import methods, summarise
from propsim.datasets.airframe import load_airframe
from propsim.datasets.dataset import generate
from propsim.datasets.family import load_family
from propsim.datasets.fleet import generate_fleet
from propsim.datasets.noise_bank import noise_mix
from propsim.io.files import write_json

CLASSES = CLASS_SETS["binary"]


def run_transfer(path: str | Path, progress: bool | None = None) -> Path:
    """Run (or finish) a ``kind: transfer`` experiment file; returns the run folder."""
    from diag.experiments.transfer.report import write_report

    exp = load_transfer_experiment(path)
    started = time.perf_counter()
    run_dir = Path(exp.runs_dir) / exp.name
    (run_dir / "seeds").mkdir(parents=True, exist_ok=True)
    say(f"{exp.name}: generating or reusing datasets in {exp.data_dir}/")
    data = prepare_data(exp, progress)
    key, sets = experiment_key(exp), pretraining_sets(data, exp.protocol.leave_one_out)
    networks = {name: {m: pretrained(exp, m, folders, run_dir, pretraining_key(exp), progress,
                                     name) for m in exp.networks}
                for name, folders in sets.items()}
    features = BaselineFeatures(data["blades"])
    seeds = [cached_seed(exp.name, seed, run_dir, key, "fine-tuning and testing",
                         lambda seed=seed: run_seed(exp, data, networks, sets, features, seed,
                                                    run_dir / "models" / f"seed{seed}",
                                                    progress))
             for seed in exp.protocol.seeds]
    summary = summarise(exp, data, seeds, networks, sets, run_dir,
                        time.perf_counter() - started)
    write_json(run_dir / "metrics.json", summary)
    write_report(exp, summary, run_dir)
    say(f"{exp.name}: done in {summary['wall_s']:.0f} s")
    return run_dir


def prepare_data(exp: TransferExperiment, progress=None) -> dict:
    """The fleet's folder and each held-out airframe's pool and test folders."""
    f, t = exp.fleet, exp.target_data
    family = load_family(f.family)
    fleet_noise = noise_mix(f.noise, f.noise_snr_db)
    fleet = generate_fleet(family, Path(exp.data_dir) / _fleet_name(exp), f.airframes,
                           f.clips_per_cell, f.duration_s, f.seed, exp.workers, progress,
                           noise=fleet_noise)
    blades = {p.stem: yaml.safe_load(p.read_text())["propeller"]["blades"]
              for p in (fleet / "airframes").glob("*.yaml")}
    out = {"fleet": fleet, "targets": {}, "blades": blades,
           "noise": {"fleet": fleet_noise.bank.describe()}}
    for target in exp.targets:
        frame = load_airframe(target)
        blades[frame.name] = frame.propeller.blades
        made = {}
        for part, clips, seed, noise, snr in (
                ("pool", t.pool, t.pool_seed, t.pool_noise, t.pool_snr_db),
                ("test", t.test, t.test_seed, t.test_noise, t.test_snr_db)):
            mix = noise_mix(noise, snr)
            counts = clips.as_counts()
            name = (f"{frame.name}_{t.duration_s:g}s_{part}_"
                    f"{'-'.join(str(counts[c]) for c in counts)}_{_slug(noise)}_seed{seed}")
            made[part] = generate(frame, Path(exp.data_dir) / name, counts, t.duration_s, seed,
                                  exp.workers, progress, noise=mix)
            out["noise"][f"{frame.name} {part}"] = mix.bank.describe()
        out["targets"][frame.name] = made
    return out


def pretrained(exp: TransferExperiment, model: str, folders: list[Path], run_dir: Path,
               key: str, progress, name: str = FLEET) -> Path:
    """``model`` pretrained on ``folders`` (the fleet; or, leaving a target out, the fleet and
    the other targets' pools) once (first seed), saved as ``<model>_<name>.pt`` and reused while
    the experiment is unchanged: what a user would start fine-tuning from."""
    out = run_dir / "models" / f"{model}_{name}.pt"
    stamp, key = out.with_suffix(".key"), f"{key}-seed{exp.protocol.seeds[0]}"
    if out.exists() and stamp.exists() and stamp.read_text() == key:
        return out
    out.parent.mkdir(parents=True, exist_ok=True)
    t = exp.training
    say(f"{exp.name}: pretraining {model} ({name}) on {', '.join(map(str, folders))}")
    pretrain(folders, out, TrainConfig(model=model, epochs=t.pretrain_epochs,
                                       seed=exp.protocol.seeds[0], window_s=t.window_s,
                                       batch_size=t.batch_size, progress=progress,
                                       features=network_features(exp, model)))
    stamp.write_text(key)
    return out


def network_features(exp: TransferExperiment, model: str) -> dict:
    """FeatureSettings overrides of ``model``: order tracking is propnet's option alone."""
    if model == "propnet" and exp.propnet_order_bpf_hz:
        return {"order_bpf_hz": exp.propnet_order_bpf_hz}
    return {}


class BaselineFeatures:
    """Shaft-order features of every clip, each computed once, padded to the width of the most
    blades anywhere (fewer blades give fewer orders), so fleet and target rows line up."""

    def __init__(self, blades: dict):
        self.blades, self.table = blades, {}
        self.width = len(order_grid(max(blades.values())))

    def __call__(self, data: Dataset) -> np.ndarray:
        todo = data.subset([c for c in data.clips if c.path not in self.table])
        if len(todo):
            counts = [self.blades.get(c.airframe, 2) for c in todo.clips]
            rows = [np.pad(r, (0, self.width - len(r)), constant_values=r.min())
                    for r in dataset_features(todo, counts)]
            self.table.update(zip((c.path for c in todo.clips), rows))
        return np.array([self.table[c.path] for c in data.clips])


def run_seed(exp, data, networks, sets, features, seed, models: Path, progress=None) -> dict:
    """Per held-out airframe: each method's test result at every K of the learning curve, from
    the fleet, and its ceiling (``ceiling.py``); with leave_one_out also from the fleet and the
    other pools (``leave_one_out``)."""
    models.mkdir(parents=True, exist_ok=True)
    fitted_on = {name: load_datasets(folders) for name, folders in sets.items()}
    bands = SnrBands.even(exp.target_data.test_snr_db, exp.protocol.snr_bands)
    result = {}
    for name, parts in data["targets"].items():
        pool = load_dataset(parts["pool"])
        slices = sliced_test_folder(str(parts["test"]), bands.edges, exp.protocol.audible_db)
        shared = (features, pool, slices, seed, models, progress)
        overrides = {m: network_features(exp, m) for m in exp.networks}
        result[name] = {
            **target_curve(exp, networks[FLEET], fitted_on[FLEET], name, *shared),
            CEILING: ceiling_scores(exp.training, overrides, features, pool, slices, name, seed,
                                    models, progress),
            "audible_faults": slices.faults_in(AUDIBLE), "faults": _faulty_count(slices.test),
            "band_clips": _band_clips(slices, bands), "pool_clips": len(pool)}
        if exp.protocol.leave_one_out:
            out = left_out(name)
            result[name]["leave_one_out"] = target_curve(exp, networks[out], fitted_on[out], out,
                                                         *shared)
    return {"targets": result}


def target_curve(exp, networks: dict, fitted_on: Dataset, tag: str, features, pool: Dataset,
                 slices: SlicedTest, seed: int, models: Path, progress=None) -> dict:
    """Each method's result on the test set and its ``slices`` at every K (``scoring.scored``):
    the ``networks`` fine-tuned on K clips per class of ``pool`` (saved as
    ``<model>_<tag>_<K>shots.pt``), the baseline fitted on ``fitted_on`` plus those clips."""
    test = slices.test
    curve = {m: {} for m in methods(exp)}
    for k in exp.protocol.learning_curve:
        for m in exp.networks:
            model = networks[m]
            if k:
                model = finetune(model, pool, k, models / f"{m}_{tag}_{k}shots.pt",
                                 finetune_config(
                                     seed=seed, epochs=exp.training.finetune_epochs,
                                     window_s=exp.training.window_s, new_head=False,
                                     val_per_class=exp.protocol.val_per_class,
                                     evaluate_rest=False, progress=progress))["model"]
            curve[m][str(k)] = scored(*network_probabilities(model, test), slices)
        # the very shots finetune draws (diag.core.data.select_shots)
        shots = split_counts(pool, [k, None], CLASSES, seed)[0] if k else pool.subset([])
        fitted = fitted_on.subset(fitted_on.clips + shots.clips)
        baseline = fit_baseline(fitted, features(fitted), CLASSES)
        curve["baseline"][str(k)] = scored(baseline.probabilities(features(test)), CLASSES,
                                           slices)
    return curve


def _faulty_count(data: Dataset) -> int:
    return sum(c.label == "faulty" for c in data.clips)


def _band_clips(slices: SlicedTest, bands: SnrBands) -> dict:
    """Healthy and faulty test clips per SNR band: how much each band's figures rest on."""
    out = {}
    for label in bands.labels:
        part = slices.part(label)
        faulty = _faulty_count(part)
        out[label] = {"healthy": len(part) - faulty, "faulty": faulty}
    return out


def experiment_key(exp: TransferExperiment) -> str:
    """Changes whenever anything that shapes a seed's results changes (not the seeds list)."""
    return settings_key(_relevant(exp))


def pretraining_key(exp: TransferExperiment) -> str:
    """The key of the pretrained models: the experiment's without leave_one_out, which adds
    models but changes none, so turning it on keeps the fleet models; nor snr_bands, which
    only cuts the test sets."""
    relevant = _relevant(replace(exp, protocol=replace(exp.protocol, leave_one_out=False)))
    relevant["protocol"].pop("snr_bands")
    relevant.pop("networks", None)  # each network's own file: adding one changes no other
    return settings_key(relevant)


def _relevant(exp: TransferExperiment) -> dict:
    """The settings a seed's results depend on. Options left out at their defaults (networks
    too), so runs made before them keep their cached seeds; but snr_bands always in, default or
    not: seeds saved before it lack the bands, the ceiling and the ROC-AUCs, and must be made
    again."""
    relevant = {k: v for k, v in exp.to_dict().items()
                if k not in ("description", "source_file")
                and not (k == "propnet_order_bpf_hz" and not v)
                and not (k == "networks" and tuple(v) == DEFAULT_NETWORKS)}
    relevant["protocol"] = {k: v for k, v in relevant["protocol"].items()
                            if k != "seeds" and not (k == "leave_one_out" and not v)}
    return relevant


def _fleet_name(exp: TransferExperiment) -> str:
    f = exp.fleet
    return (f"{Path(f.family).stem}_{f.airframes}x{f.clips_per_cell}_{f.duration_s:g}s_"
            f"{_slug(f.noise)}_seed{f.seed}")


def _slug(spec: str) -> str:
    """A noise spec as a folder-name part: a user's folder by its last name."""
    return Path(spec).name or "noise"
