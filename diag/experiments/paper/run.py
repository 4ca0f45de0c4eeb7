"""`diag run`: the whole job of an experiment file, from generated data to runs/<name>/report.md.

Stages: generate the datasets (reusing folders already there), pretrain ``propnet`` once on a
synthetic fleet that never includes the target, then per seed the paper's rows for the
reference ``paper_cnn`` and for our pipeline (the pretrained ``propnet`` fine-tuned on A, then
on B), the learning curve over shots per class with the two baselines, then the report. Each
finished seed is saved to ``runs/<name>/seeds/seed<N>.json`` and a rerun with the same
experiment skips it, so an interrupted run loses one seed at most.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from diag.core.baseline import dataset_features, fit_baseline
from diag.core.data import CLASS_SETS, Dataset, load_dataset, split_counts, targets
from diag.core.evaluate import evaluate
from diag.core.train import TrainConfig, finetune, finetune_config, train_from_scratch
from diag.experiments.common import (
    cached_seed,
    generated,
    models_made,
    pretrain_fleet,
    say,
    seed_stats,
    settings_key,
    tuned_model_name,
)
from diag.experiments.config import Experiment, load_experiment
from propsim.datasets.airframe import load_airframe
from propsim.io.files import write_json
from propsim.io.lock import exclusive_lock

CLASSES = CLASS_SETS["binary"]
PIPELINES = ("paper_cnn", "propnet")


def run_experiment(path: str | Path | None = None, progress: bool | None = None) -> Path:
    """Run (or finish) the experiment file at ``path`` (default: quickstart); returns the run
    folder."""
    from diag.experiments.paper.report import write_report

    exp = load_experiment(path)
    started = time.perf_counter()
    run_dir = Path(exp.runs_dir) / exp.name
    (run_dir / "seeds").mkdir(parents=True, exist_ok=True)
    with exclusive_lock(run_dir, str(run_dir)):  # one writer per run folder
        say(f"{exp.name}: generating or reusing datasets in {exp.data_dir}/")
        data = prepare_data(exp, progress)
        key = _experiment_key(exp)
        data["pretrained"] = pretrain_fleet(exp.name, data["fleet"], exp.training,
                                            exp.protocol.seeds[0], run_dir, key, progress)
        seeds = [_seed_result(exp, data, seed, run_dir, key, progress)
                 for seed in exp.protocol.seeds]
        latency = None
        if exp.latency.episodes:
            from diag.experiments.paper.latency_stage import latency_stage
            say(f"{exp.name}: online detection, {exp.latency.episodes} flights and as many "
                f"calibration flights")
            latency = latency_stage(exp, data, run_dir, progress)
        summary = summarise(exp, seeds, latency, time.perf_counter() - started)
        summary["models"] = models_made(run_dir)
        write_json(run_dir / "metrics.json", summary)
        write_report(exp, summary, seeds, run_dir)
        say(f"{exp.name}: done in {summary['wall_s']:.0f} s")
        return run_dir


def prepare_data(exp: Experiment, progress=None) -> dict:
    """Generate (or reuse) every dataset the experiment needs; folder names say what is inside."""
    def made(airframe_path, generation):
        return generated(airframe_path, generation, exp.data_dir, exp.workers, progress)

    return {"source": made(exp.source, exp.paper_data), "target": made(exp.target, exp.paper_data),
            "fleet": [made(f, exp.fleet_data) for f in exp.fleet],
            "blades": {Path(f).stem: load_airframe(f).propeller.blades
                       for f in (exp.source, exp.target, *exp.fleet)}}


def _seed_result(exp, data, seed, run_dir, key, progress) -> dict:
    def compute() -> dict:
        models = run_dir / "models" / f"seed{seed}"
        models.mkdir(parents=True, exist_ok=True)
        return run_seed(exp, data, seed, models, progress)

    return cached_seed(exp.name, seed, run_dir, key, "training and evaluating", compute)


def run_seed(exp: Experiment, data: dict, seed: int, models: Path, progress=None) -> dict:
    """The paper's four rows for both pipelines and the learning curve, for one seed."""
    p, t = exp.protocol, exp.training
    source, target = load_dataset(data["source"]), load_dataset(data["target"])
    a_train, a_val, a_test = split_counts(
        source, [p.train_per_class, p.val_per_class, p.test_per_class], CLASSES, seed)
    common = {"seed": seed, "window_s": t.window_s, "batch_size": t.batch_size,
              "progress": progress}

    paper_a = train_from_scratch(a_train, models / "paper_cnn_A.pt", TrainConfig(
        model="paper_cnn", epochs=t.scratch_epochs, **common), val=a_val)["model"]
    fleet = data["pretrained"]
    ours_a = finetune(fleet, a_train.subset(a_train.clips + a_val.clips), p.train_per_class,
                      models / "propnet_A.pt", _tune(exp, seed, progress, new_head=False))["model"]
    trained_on_a = {"paper_cnn": paper_a, "propnet": ours_a}

    rows, confusion = {}, {}
    for pipeline, model in trained_on_a.items():
        rows[pipeline] = {"A": evaluate(model, a_test)["accuracy"],
                          "B_no_transfer": evaluate(model, target)["accuracy"]}
        for k in p.shots:
            tuned = finetune(model, target, k, models / tuned_model_name(pipeline, k),
                             _tune(exp, seed, progress, new_head=pipeline == "paper_cnn",
                                   val_per_class=p.target_val_per_class))
            test = tuned["metrics"]["test"]
            rows[pipeline][f"B_{2 * k}_clips"] = test["accuracy"]
            confusion[pipeline] = {"shots": k, **{key: test[key] for key in  # most shots
                                                  ("classes", "confusion", "accuracy", "n")}}
    curve = learning_curve(exp, data, target, a_train, trained_on_a, seed, models, progress)
    return {"rows": rows, "confusion": confusion, "curve": curve, "n_target": len(target)}


def learning_curve(exp, data, target: Dataset, a_train: Dataset, trained_on_a: dict, seed: int,
                   models: Path, progress=None) -> dict:
    """Accuracy on a fixed test set of the target for K shots per class (keys: str(K)).

    Per class, a pool of max(K) clips and a validation set are drawn once; the rest of the
    target is the test set, the same for every K and method.
    """
    p, t = exp.protocol, exp.training
    most = max(p.learning_curve)
    pool, test = split_counts(target, [most + p.target_val_per_class, None], CLASSES, seed)
    features = _baseline_features(data, [a_train, pool, test])
    curve = {name: {} for name in ("propnet", "paper_cnn_from_A", "paper_cnn_scratch", "baseline")}
    for k in p.learning_curve:
        for name, model in (("propnet", trained_on_a["propnet"]),
                            ("paper_cnn_from_A", trained_on_a["paper_cnn"])):
            if k:
                model = finetune(model, pool, k, models / f"curve_{name}_{k}.pt", _tune(
                    exp, seed, progress, new_head=name != "propnet",
                    val_per_class=p.target_val_per_class, evaluate_rest=False))["model"]
            curve[name][str(k)] = evaluate(model, test)["accuracy"]
        shots, val, _ = split_counts(pool, [k, p.target_val_per_class, None], CLASSES, seed)
        if k:
            scratch = train_from_scratch(shots, models / f"curve_scratch_{k}.pt", TrainConfig(
                model="paper_cnn", epochs=t.scratch_epochs, seed=seed, window_s=t.window_s,
                batch_size=t.batch_size, progress=progress), val=val)["model"]
            curve["paper_cnn_scratch"][str(k)] = evaluate(scratch, test)["accuracy"]
        else:
            curve["paper_cnn_scratch"][str(k)] = None  # nothing to learn from
        fitted = a_train.subset(a_train.clips + shots.clips)
        baseline = fit_baseline(fitted, features(fitted), CLASSES)
        predicted = baseline.probabilities(features(test)).argmax(axis=1)
        curve["baseline"][str(k)] = float(np.mean(predicted == targets(test, CLASSES)))
    return curve


def _tune(exp: Experiment, seed: int, progress, new_head: bool, val_per_class: int | None = None,
          evaluate_rest: bool = True) -> TrainConfig:
    t = exp.training
    return finetune_config(seed=seed, epochs=t.finetune_epochs, window_s=t.window_s,
                           new_head=new_head, progress=progress, evaluate_rest=evaluate_rest,
                           val_per_class=val_per_class or exp.protocol.val_per_class)


def _baseline_features(data: dict, datasets: list[Dataset]):
    """Order features of every clip, computed once; returns a lookup for any subset."""
    blades = data["blades"]
    table = {}
    for d in datasets:
        counts = [blades.get(c.airframe, 2) for c in d.clips]
        table.update(zip((c.path for c in d.clips), dataset_features(d, counts)))
    return lambda d: np.array([table[c.path] for c in d.clips])


def summarise(exp: Experiment, seeds: list[dict], latency: dict | None, wall_s: float) -> dict:
    """Mean and spread over seeds of every row and curve point."""
    rows = {pipeline: {row: seed_stats([s["rows"][pipeline][row] for s in seeds])
                       for row in seeds[0]["rows"][pipeline]} for pipeline in PIPELINES}
    curve = {name: {str(k): seed_stats([s["curve"][name][str(k)] for s in seeds])
                    for k in exp.protocol.learning_curve}
             for name in seeds[0]["curve"]}
    return {"experiment": exp.name, "seeds": list(exp.protocol.seeds), "rows": rows,
            "learning_curve": curve, "latency": latency, "wall_s": round(wall_s, 1),
            "seed_wall_s": [s.get("wall_s") for s in seeds],  # earlier runs' seeds included
            "config": exp.to_dict()}


def _experiment_key(exp: Experiment) -> str:
    """Changes whenever anything that shapes a seed's results changes (not the list of seeds:
    adding one keeps the others, nor where the experiment file sits)."""
    relevant = {k: v for k, v in exp.to_dict().items()
                if k not in ("description", "latency", "source_file")}
    relevant["protocol"] = {k: v for k, v in relevant["protocol"].items() if k != "seeds"}
    return settings_key(relevant)
