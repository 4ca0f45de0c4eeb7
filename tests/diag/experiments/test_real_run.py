"""diag run on a kind: real experiment: skipped cleanly without recordings, and the whole path
on stand-in recordings that the test renders (the real ones may not be on the machine)."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf
import yaml

from diag.cli import main
from diag.experiments.config import EXPERIMENTS
from diag.experiments.real.run import split_by_recording
from propsim.datasets.airframe import AIRFRAMES, load_airframe
from propsim.datasets.recipe import sample_recipe
from propsim.io.errors import UserError
from propsim.physics.synth import render

REAL_BEBOP = EXPERIMENTS / "real_bebop.yaml"


def test_without_recordings_it_says_so_once_and_writes_nothing(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("PROPDIAG_REALDATA", raising=False)
    assert main(["run", str(REAL_BEBOP), "--recordings", str(tmp_path / "nowhere")]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "skipped: no recordings at" in err[0] and "nowhere" in err[0]
    assert not (tmp_path / "runs").exists() and not (tmp_path / "data").exists()


def test_split_keeps_each_recording_on_one_side():
    files = [Path(f"rec{r}-clip_{k}.wav") for r in range(10) for k in range(3)]
    train, held = split_by_recording(files, 4, "-", seed=1)
    recordings = lambda fs: {f.name.split("-")[0] for f in fs}  # noqa: E731
    assert len(train) == 4 and len(recordings(train)) == 4
    assert not recordings(train) & recordings(held) and len(held) == 18
    assert split_by_recording(files, 4, "-", seed=1) == (train, held)
    assert split_by_recording(files, 4, "-", seed=2)[0] != train


def _stand_in_recordings(root: Path) -> None:
    """A three-blade drone (8 recordings of 2 clips, 2 of them 'mixed_') and a two-blade one."""
    for folder, airframe, names in (
            ("drone", "quad_7in", [f"R{r}-clip_{k}" for r in range(6) for k in range(2)]
             + [f"mixed_{r}-clip_{k}" for r in range(2) for k in range(2)]),
            ("other", "micro_3in", [f"M0-clip_{k}" for k in range(3)])):
        frame = load_airframe(AIRFRAMES / f"{airframe}.yaml")
        (root / folder).mkdir(parents=True)
        for i, name in enumerate(names):
            samples = render(sample_recipe(frame, "healthy", "medium", 100 + i, 1.0))
            sf.write(root / folder / f"{name}.wav", samples, frame.sample_rate, subtype="PCM_16")


def _noise_folder(folder: Path, hz: float) -> str:
    """A user's folder of noise: two files of a tone over white noise."""
    folder.mkdir()
    rng = np.random.default_rng(int(hz))
    t = np.arange(32000) / 16000
    for k in range(2):
        noise = 0.1 * np.sin(2 * np.pi * hz * t) + 0.02 * rng.standard_normal(t.size)
        sf.write(folder / f"noise{k}.wav", noise, 16000, subtype="PCM_16")
    return str(folder)


@pytest.mark.slow
def test_the_real_path_runs_end_to_end_on_stand_in_recordings(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    _stand_in_recordings(tmp_path / "recordings")
    experiment = {
        "name": "stand_in", "kind": "real", "description": "stand-in recordings",
        "recordings": {"root": str(tmp_path / "nowhere"),
                       "drone": {"folder": "drone", "blades": 3},
                       "others": [{"folder": "other", "blades": 2}], "train_clips": 4},
        "base": str(AIRFRAMES / "quad_7in.yaml"), "fleet": [str(AIRFRAMES / "micro_3in.yaml")],
        "fleet_data": {"clips": {"healthy": 2, "prop_a": 1, "prop_b": 1}, "duration_s": 1.0},
        "twin_data": {"clips": {"healthy": 1, "prop_a": 1, "prop_b": 1}, "duration_s": 1.0},
        "injected_per_clip": 2, "min_signature_db": -100.0,
        "train_noise": _noise_folder(tmp_path / "train_noise", 3000.0),
        "test_noise": _noise_folder(tmp_path / "test_noise", 5000.0),
        "training": {"pretrain_epochs": 1, "finetune_epochs": 1}, "seeds": [0]}
    path = tmp_path / "stand_in.yaml"
    path.write_text(yaml.safe_dump(experiment))
    assert main(["run", str(path), "--recordings", str(tmp_path / "recordings")]) == 0
    run = tmp_path / "runs" / "stand_in"
    metrics = json.loads((run / "metrics.json").read_text())
    seed = json.loads((run / "seeds" / "seed0.json").read_text())
    mixed_trained = sum(f.startswith("mixed_") for f in seed["train_clips"])
    # 4 of 8 recordings (2 clips each) give one user clip each; the other 4 are held out
    assert metrics["n"]["held_augmented"] == 2 * (2 - mixed_trained)
    assert metrics["n"]["held_raw"] + metrics["n"]["held_augmented"] == 8
    assert metrics["n"]["other_other"] == 3
    assert metrics["n"]["held_noise"] == metrics["n"]["held_raw"]  # each raw held-out clip, mixed
    with open(run / "seeds" / "seed0" / "distracted_train" / "manifest.csv") as f:
        copies = [json.loads(row["distractor"]) for row in csv.DictReader(f)]
    assert len(copies) == 4 * 4  # 4 per user clip, each a file of the user's noise folder
    assert {c["kind"] for c in copies} == {"noise_file"}
    assert {Path(c["file"]).name for c in copies} <= {"noise0.wav", "noise1.wav"}
    assert metrics["n"]["injected_prop_a"] == metrics["n"]["held_raw"]  # 2 per raw clip
    for pipeline in ("naive", "twin", "real", "full"):  # one seed: the summary is that seed
        assert metrics["flagged"][pipeline]
        for name, stats in metrics["flagged"][pipeline].items():
            value = seed["scores"][pipeline].get(name)
            assert (stats is None) == (value is None), (pipeline, name)
            assert value is None or (stats["n"] == 1 and stats["mean"] == pytest.approx(value))
    assert len({f.split("-")[0] for f in seed["train_clips"]}) == 4
    twin = load_airframe(run / "seeds" / "seed0" / "twin.yaml")
    assert twin.propeller.blades == 3
    report = (run / "report.md").read_text()
    assert ("false alarm" in report and "injected" in report
            and "No recorded propeller break" in report and "train_noise" in report
            and "test_noise" in report)
    assert main(["run", str(path), "--recordings", str(tmp_path / "recordings")]) == 0  # resumes
    assert json.loads((run / "seeds" / "seed0.json").read_text()) == seed


def test_a_bad_real_experiment_names_the_key(tmp_path):
    data = yaml.safe_load(REAL_BEBOP.read_text())
    data["recordings"]["train_clips"] = 50
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(UserError, match="train_clips"):
        from diag.experiments.real.config import load_real_experiment
        load_real_experiment(path)


def test_an_empty_noise_folder_fails_before_anything_is_made(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "recordings" / "alemadi" / "bebop").mkdir(parents=True)
    (tmp_path / "empty").mkdir()
    data = yaml.safe_load(REAL_BEBOP.read_text())
    data["train_noise"] = str(tmp_path / "empty")
    path = tmp_path / "noisy.yaml"
    path.write_text(yaml.safe_dump(data))
    assert main(["run", str(path), "--recordings", str(tmp_path / "recordings")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "empty" in err[0]
    assert not (tmp_path / "runs").exists() and not (tmp_path / "data").exists()
