"""diag run on a kind: transfer experiment, at toy size: the learning curve, the same test
sets scored again on their healthy clips and the faults one could hear, and each airframe left
out of a pretraining on the fleet and the other airframes' pools."""

import json
from pathlib import Path

import pytest
import torch
import yaml

from diag.cli import main
from diag.core.data import load_dataset
from diag.experiments.common import audible
from diag.experiments.transfer.config import load_transfer_experiment
from diag.experiments.transfer.run import experiment_key, pretraining_key
from propsim.datasets.airframe import AIRFRAMES, load_airframe
from propsim.datasets.dataset import generate

METHODS = ("propnet", "paper_cnn", "baseline")


def test_audible_keeps_healthy_clips_and_the_faults_above_the_line(tmp_path):
    folder = generate(load_airframe(AIRFRAMES / "quad_a.yaml"), tmp_path / "d",
                      {"healthy": 1, "prop_a": 1, "prop_b": 1}, 1.0, 3, 1, False)
    data = load_dataset(folder)
    healthy = [c for c in data.clips if c.label == "healthy"]
    assert len(audible(data, -200.0)) == len(data)  # every fault is louder than -200 dB
    assert list(audible(data, 200.0).clips) == healthy  # none is louder than +200 dB


def _toy(folder: Path, targets=("quad_b",), **protocol) -> Path:
    """A toy transfer experiment file: 3 fleet airframes, 3 clips per thrust level of each
    target's pool and test set, K in {0, 1}, one seed, one epoch."""
    clips = {"healthy": 1, "prop_a": 1, "prop_b": 0, "chipped_tip": 1, "bent_blade": 0,
             "added_mass": 0, "cracked_blade": 0}
    experiment = {
        "name": "toy", "kind": "transfer",
        "fleet": {"family": "fleet", "airframes": 3, "clips_per_cell": 1, "duration_s": 1.0,
                  "noise": "synthetic"},
        "targets": [str(AIRFRAMES / f"{t}.yaml") for t in targets],
        "target_data": {"pool": dict(clips), "test": dict(clips), "duration_s": 1.0,
                        "pool_noise": "synthetic", "test_noise": "synthetic"},
        "protocol": {"learning_curve": [0, 1], "val_per_class": 1, "seeds": [0], **protocol},
        "training": {"pretrain_epochs": 1, "finetune_epochs": 1}}
    path = folder / "toy.yaml"
    path.write_text(yaml.safe_dump(experiment))
    return path


@pytest.mark.slow
def test_a_toy_transfer_run_scores_all_faults_and_the_audible_ones(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["run", str(_toy(tmp_path))]) == 0
    metrics = json.loads((tmp_path / "runs" / "toy" / "metrics.json").read_text())
    heard, total = map(int, metrics["audible"]["faults_heard"]["quad_b"].split(" of "))
    assert total == 6 and 0 <= heard <= total  # 2 faults per thrust level, 3 levels
    assert "leave_one_out" not in metrics and "Leave one airframe out" not in (
        tmp_path / "runs" / "toy" / "report.md").read_text()
    for method in METHODS:
        for k in ("0", "1"):
            assert 0 <= metrics["audible"]["learning_curve"][method][k]["mean"] <= 1
            assert 0 <= metrics["learning_curve"][method][k]["mean"] <= 1
    report = (tmp_path / "runs" / "toy" / "report.md").read_text()
    assert "the faults one could hear" in report and f"quad_b: {heard} of 6" in report


def test_leave_one_out_off_keeps_the_keys_and_on_keeps_the_pretraining_key(tmp_path):
    # runs made before the option keep their cached seeds and models; turning it on keeps the
    # fleet models (it adds models, changes none) but not the seeds (they gain its curves)
    def loaded(name, **option):
        (tmp_path / name).mkdir()
        return load_transfer_experiment(_toy(tmp_path / name, ("quad_b", "quad_a"), **option))

    absent, off, on = loaded("absent"), loaded("off", leave_one_out=False), loaded(
        "on", leave_one_out=True)
    assert experiment_key(absent) == experiment_key(off) == pretraining_key(off)
    assert experiment_key(on) != experiment_key(off) and pretraining_key(on) == pretraining_key(off)


@pytest.mark.slow
def test_leaving_each_airframe_out_pretrains_on_the_others_pools_once(tmp_path, monkeypatch,
                                                                      capsys):
    monkeypatch.chdir(tmp_path)
    path = _toy(tmp_path, ("quad_b", "quad_a"), leave_one_out=True)
    assert main(["run", str(path)]) == 0
    run = Path("runs", "toy")  # the run's paths are relative to where it ran
    metrics = json.loads((run / "metrics.json").read_text())
    left_out = metrics["leave_one_out"]
    for method in METHODS:
        for k in ("0", "1"):
            assert 0 <= left_out["learning_curve"][method][k]["mean"] <= 1
            assert 0 <= left_out["audible"]["learning_curve"][method][k]["mean"] <= 1
            for target in ("quad_b", "quad_a"):
                assert 0 <= left_out["per_airframe"][target][method][k]["mean"] <= 1
    pretrained = [Path(p) for models in left_out["pretrained_models"].values()
                  for p in models.values()]
    for target, other in (("quad_b", "quad_a"), ("quad_a", "quad_b")):
        for model in left_out["pretrained_models"][target].values():
            assert Path(model).is_file()
            assert Path(model).relative_to(run).as_posix() in metrics["models"]
            heard = {Path(d).name for d in torch.load(model, weights_only=True)
                     ["train_config"]["datasets"]}
            assert heard == {Path(d).name for d in left_out["pretrained_on"][target]}
            assert any(d.startswith(f"{other}_") and "_pool_" in d for d in heard)
            assert not any(d.startswith(f"{target}_") or "_test_" in d for d in heard)
        assert len(list(Path("data").glob(f"{target}_*_test_*"))) == 1  # made, not heard
    report = (run / "report.md").read_text()
    assert "Leave one airframe out" in report and "pretrained on the fleet + other pools" in report
    made = {p: p.stat().st_mtime_ns for p in pretrained}
    capsys.readouterr()
    assert main(["run", str(path)]) == 0
    assert "pretraining" not in capsys.readouterr().err
    assert {p: p.stat().st_mtime_ns for p in pretrained} == made
