"""`diag run`: the whole job of an experiment file, from generated data to runs/<name>/report.md.

Stages: generate the datasets (reusing folders already there), pretrain ``propnet`` once on a
synthetic fleet that never includes the target, then per seed the paper's rows for the
reference ``paper_cnn`` and for our pipeline (the pretrained ``propnet`` fine-tuned on A, then
on B), the learning curve over shots per class with the two baselines, then the report. Each finished seed is saved to ``runs/<name>/seeds/seed<N>.json``
and a rerun with the same experiment skips it, so an interrupted run loses one seed at most.
"""

from __future__ import annotations

import hashlib
import json
import sys
import time
from pathlib import Path

import numpy as np

from propsim.airframe import Airframe, load_airframe
from propsim.audio_io import write_json
from propsim.dataset import generate

from .baseline import dataset_features, fit_baseline
from .data import CLASS_SETS, Dataset, load_dataset, split_counts, targets
from .evaluate import evaluate
from .experiment import Experiment, load_experiment
from .train import TrainConfig, finetune, finetune_config, pretrain, train_from_scratch

CLASSES = CLASS_SETS["binary"]
PIPELINES = ("paper_cnn", "propnet")


def run_experiment(path: str | Path | None = None, progress: bool | None = None) -> Path:
    """Run (or finish) the experiment file at ``path`` (default: quickstart); returns the run folder."""
    from .report import write_report

    exp = load_experiment(path)
    started = time.perf_counter()
    run_dir = Path(exp.runs_dir) / exp.name
    (run_dir / "seeds").mkdir(parents=True, exist_ok=True)
    say(f"{exp.name}: generating or reusing datasets in {exp.data_dir}/")
    data = prepare_data(exp, progress)
    key = _experiment_key(exp)
    data["pretrained"] = pretrain_fleet(exp.name, data["fleet"], exp.training,
                                        exp.protocol.seeds[0], run_dir, key, progress)
    seeds = [_seed_result(exp, data, seed, run_dir, key, progress) for seed in exp.protocol.seeds]
    latency = None
    if exp.latency.episodes:
        from .latency_stage import latency_stage
        latency = latency_stage(exp, data, run_dir, progress)
    summary = summarise(exp, seeds, latency, time.perf_counter() - started)
    write_json(run_dir / "metrics.json", summary)
    write_report(exp, summary, seeds, run_dir)
    say(f"{exp.name}: done in {summary['wall_s']:.0f} s")
    return run_dir


def say(message: str) -> None:
    """A stage line on stderr: a long run shows where it is, even off a terminal."""
    print(f"diag run: {message}", file=sys.stderr, flush=True)


def prepare_data(exp: Experiment, progress=None) -> dict:
    """Generate (or reuse) every dataset the experiment needs; folder names say what is inside."""
    def made(airframe_path, generation):
        return generated(airframe_path, generation, exp.data_dir, exp.workers, progress)

    return {"source": made(exp.source, exp.paper_data), "target": made(exp.target, exp.paper_data),
            "fleet": [made(f, exp.fleet_data) for f in exp.fleet],
            "blades": {Path(f).stem: load_airframe(f).propeller.blades
                       for f in (exp.source, exp.target, *exp.fleet)}}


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
    out = run_dir / "models" / "propnet_fleet.pt"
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


def _seed_result(exp, data, seed, run_dir, key, progress) -> dict:
    def compute() -> dict:
        models = run_dir / "models" / f"seed{seed}"
        models.mkdir(parents=True, exist_ok=True)
        return run_seed(exp, data, seed, models, progress)

    return cached_seed(exp.name, seed, run_dir, key, "training and evaluating", compute)


def cached_seed(name: str, seed: int, run_dir: Path, key: str, what: str, compute) -> dict:
    """A seed's result: from ``run_dir/seeds/seed<N>.json`` when it was made with the same
    experiment ``key``, else ``compute()`` (timed) and saved there, so that an interrupted run
    loses one seed at most."""
    saved = run_dir / "seeds" / f"seed{seed}.json"
    if saved.exists():
        result = json.loads(saved.read_text())
        if result.get("experiment_key") == key:
            say(f"{name}: seed {seed} already done ({saved})")
            return result
    say(f"{name}: seed {seed}: {what}")
    started = time.perf_counter()
    result = {"seed": seed, "experiment_key": key, **compute()}
    result["wall_s"] = round(time.perf_counter() - started, 1)
    write_json(saved, result)
    return result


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
            tuned = finetune(model, target, k, models / f"{pipeline}_B_{k}shots.pt",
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
    def stats(values):
        values = [v for v in values if v is not None]
        if not values:
            return None
        return {"mean": float(np.mean(values)), "std": float(np.std(values)),
                "min": float(np.min(values)), "n": len(values)}

    rows = {pipeline: {row: stats([s["rows"][pipeline][row] for s in seeds])
                       for row in seeds[0]["rows"][pipeline]} for pipeline in PIPELINES}
    curve = {name: {str(k): stats([s["curve"][name][str(k)] for s in seeds])
                    for k in exp.protocol.learning_curve}
             for name in seeds[0]["curve"]}
    return {"experiment": exp.name, "seeds": list(exp.protocol.seeds), "rows": rows,
            "learning_curve": curve, "latency": latency, "wall_s": round(wall_s, 1),
            "seed_wall_s": [s.get("wall_s") for s in seeds],  # earlier runs' seeds included
            "config": exp.to_dict()}


def _experiment_key(exp: Experiment) -> str:
    """Changes whenever anything that shapes a seed's results changes (not the list of seeds:
    adding one keeps the others)."""
    relevant = {k: v for k, v in exp.to_dict().items() if k not in ("description", "latency")}
    relevant["protocol"] = {k: v for k, v in relevant["protocol"].items() if k != "seeds"}
    return hashlib.sha256(json.dumps(relevant, sort_keys=True).encode()).hexdigest()[:16]
