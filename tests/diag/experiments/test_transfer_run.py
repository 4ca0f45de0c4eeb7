"""diag run on a kind: transfer experiment, at toy size: the learning curve and its ceiling,
the same test sets scored again per SNR band and on their healthy clips with the faults one
could hear and with the buried ones, and each airframe left out of a pretraining on the fleet
and the other airframes' pools."""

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


def _in_unit(stats, allow_none=False) -> bool:
    """A seed_stats figure whose mean, min and max lie in [0, 1] (None only where allowed)."""
    if stats is None:
        return allow_none
    return all(0 <= stats[key] <= 1 for key in ("mean", "min", "max"))


@pytest.mark.slow
def test_a_toy_transfer_run_scores_all_faults_the_audible_ones_the_bands_and_the_ceiling(
        tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["run", str(_toy(tmp_path))]) == 0
    run = tmp_path / "runs" / "toy"
    metrics = json.loads((run / "metrics.json").read_text())
    heard, total = map(int, metrics["audible"]["faults_heard"]["quad_b"].split(" of "))
    assert total == 6 and 0 <= heard <= total  # 2 faults per thrust level, 3 levels
    assert metrics["buried"]["faults_buried"]["quad_b"] == f"{total - heard} of 6"
    assert "leave_one_out" not in metrics and "Leave one airframe out" not in (
        run / "report.md").read_text()
    bands = metrics["snr_bands"]
    assert list(bands["bands"]) == ["[-5, -1.67)", "[-1.67, 1.67)", "[1.67, 5]"]
    assert sum(n["healthy"] + n["faulty"] for n in bands["clips"].values()) == 9
    for method in METHODS:
        for k in ("0", "1"):
            assert _in_unit(metrics["audible"]["learning_curve"][method][k])
            assert _in_unit(metrics["buried"]["learning_curve"][method][k])
            assert _in_unit(metrics["learning_curve"][method][k])
            assert _in_unit(metrics["roc_auc"]["learning_curve"][method][k])
            for part in ("audible", "buried"):  # None only where a part has no fault
                assert _in_unit(metrics[part]["roc_auc"][method][k], allow_none=True)
            for label, band in bands["bands"].items():
                clips = bands["clips"][label]
                assert _in_unit(band["accuracy"][method][k], allow_none=not sum(clips.values()))
                assert _in_unit(band["roc_auc"][method][k], allow_none=not all(clips.values()))
        ceiling = metrics["ceiling"]
        assert _in_unit(ceiling["accuracy"][method]) and _in_unit(ceiling["roc_auc"][method])
        assert _in_unit(ceiling["per_airframe"]["quad_b"][method])
        assert _in_unit(metrics["audible"]["ceiling"]["accuracy"][method])
        assert _in_unit(metrics["buried"]["ceiling"]["accuracy"][method])
        for label, band in bands["bands"].items():
            assert _in_unit(band["ceiling"]["accuracy"][method],
                            allow_none=not sum(bands["clips"][label].values()))
    assert metrics["ceiling"]["pool_clips"] == {"quad_b": 9}
    pool = next(Path("data").glob("quad_b_*_pool_*")).name
    for network in METHODS[:2]:  # trained from scratch on the target's pool, nothing else
        model = run / "models" / "seed0" / f"{network}_quad_b_ceiling.pt"
        record = torch.load(model, weights_only=True)["train_config"]
        assert [Path(d).name for d in record["datasets"]] == [pool]
        assert "pretrained_from" not in record
        assert f"models/seed0/{network}_quad_b_ceiling.pt" in metrics["models"]
    report = (run / "report.md").read_text()
    assert "the faults one could hear" in report and f"quad_b: {heard} of 6" in report
    for section in ("## By SNR band", "| propnet | [-1.67, 1.67) dB |", "buried (< 0 dB)",
                    "ceiling: own pool", "ROC-AUC:"):
        assert section in report
    # fewer bands: the seed is made again (its figures change), the pretrained models kept
    path = _toy(tmp_path, snr_bands=2)
    capsys.readouterr()
    assert main(["run", str(path)]) == 0
    err = capsys.readouterr().err
    assert "pretraining" not in err and "fine-tuning and testing" in err
    metrics = json.loads((run / "metrics.json").read_text())
    assert list(metrics["snr_bands"]["bands"]) == ["[-5, 0)", "[0, 5]"]


def test_snr_bands_key_the_seeds_but_not_the_pretrained_models(tmp_path):
    # a seed saved before the bands (or with other bands) lacks their figures: made again
    def loaded(name, **option):
        (tmp_path / name).mkdir()
        return load_transfer_experiment(_toy(tmp_path / name, **option))

    three, two = loaded("three"), loaded("two", snr_bands=2)
    assert experiment_key(three) != experiment_key(two)
    assert pretraining_key(three) == pretraining_key(two)


def test_leave_one_out_off_keeps_the_keys_and_on_keeps_the_pretraining_key(tmp_path):
    # runs made before the option keep their cached seeds and models; turning it on keeps the
    # fleet models (it adds models, changes none) but not the seeds (they gain its curves)
    def loaded(name, **option):
        (tmp_path / name).mkdir()
        return load_transfer_experiment(_toy(tmp_path / name, ("quad_b", "quad_a"), **option))

    absent, off, on = loaded("absent"), loaded("off", leave_one_out=False), loaded(
        "on", leave_one_out=True)
    assert experiment_key(absent) == experiment_key(off)
    assert pretraining_key(absent) == pretraining_key(off) == pretraining_key(on)
    assert experiment_key(on) != experiment_key(off)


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


def test_networks_at_their_default_keep_the_keys_and_another_keeps_the_pretraining_key(
        tmp_path):
    # runs made before the option keep their seeds; adding a network adds its own model file,
    # changes no other, and remakes the seeds (they gain its curve)
    def loaded(name, networks=None):
        (tmp_path / name).mkdir()
        path = _toy(tmp_path / name)
        if networks is not None:
            experiment = yaml.safe_load(path.read_text())
            path.write_text(yaml.safe_dump({**experiment, "networks": networks}))
        return load_transfer_experiment(path)

    absent, default = loaded("absent"), loaded("default", ["propnet", "paper_cnn"])
    more = loaded("more", ["propnet", "paper_cnn", "streamnet"])
    assert experiment_key(absent) == experiment_key(default) != experiment_key(more)
    assert pretraining_key(absent) == pretraining_key(more)


@pytest.mark.slow
def test_a_toy_transfer_run_of_streamnet_alone_scores_it_beside_the_baseline(tmp_path,
                                                                            monkeypatch):
    monkeypatch.chdir(tmp_path)
    path = _toy(tmp_path)
    path.write_text(yaml.safe_dump({**yaml.safe_load(path.read_text()),
                                    "networks": ["streamnet"]}))
    assert main(["run", str(path)]) == 0
    run = tmp_path / "runs" / "toy"
    metrics = json.loads((run / "metrics.json").read_text())
    assert list(metrics["learning_curve"]) == ["streamnet", "baseline"]
    assert _in_unit(metrics["learning_curve"]["streamnet"]["1"])
    assert _in_unit(metrics["ceiling"]["roc_auc"]["streamnet"])
    assert (run / "models" / "streamnet_fleet.pt").exists()
    assert not (run / "models" / "propnet_fleet.pt").exists()
    report = (run / "report.md").read_text()
    assert "| streamnet, pretrained on the fleet |" in report and "| propnet" not in report
