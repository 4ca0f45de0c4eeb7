"""diag inject and fine-tuning on mixed evidence: what a user with only healthy clips runs."""

import csv
import json
import shutil

import pytest
import torch

from diag.cli import main
from diag.core.data import load_dataset
from diag.core.train import balance_weights, finetune_all, finetune_config
from diag.recordings.inject import inject_dataset
from propsim.datasets.airframe import AIRFRAMES, load_airframe
from propsim.io.errors import UserError


@pytest.fixture(scope="module")
def healthy(quad_a):
    data = load_dataset(quad_a)
    return data.subset(c for c in data.clips if c.label == "healthy")


def _rows(folder):
    with open(folder / "manifest.csv", newline="") as handle:
        return list(csv.DictReader(handle))


@pytest.mark.slow
def test_injected_clips_are_marked_and_replayable(healthy, tmp_path):
    frame = load_airframe(AIRFRAMES / "quad_a.yaml")
    few = healthy.subset(healthy.clips[:3])
    made = inject_dataset(few, frame, tmp_path / "a", per_clip=2, seed=5, progress=False)
    rows = _rows(tmp_path / "a")
    assert len(made) == 6 and {c.label for c in made.clips} == {"faulty"}
    assert {r["evidence"] for r in rows} == {"injected"}
    assert [r["condition"] for r in rows] == ["prop_a", "prop_b"] * 3
    assert rows[0]["source_file"] == str(few.clips[0].path)
    assert json.loads(rows[0]["injection"])["condition"] == "prop_a"
    inject_dataset(few, frame, tmp_path / "b", per_clip=2, seed=5, progress=False)
    assert [(tmp_path / "a" / r["path"]).read_bytes() for r in rows] == \
           [(tmp_path / "b" / r["path"]).read_bytes() for r in _rows(tmp_path / "b")]


@pytest.mark.slow
def test_quiet_faults_can_be_left_out(healthy, tmp_path):
    frame = load_airframe(AIRFRAMES / "quad_a.yaml")
    few = healthy.subset(healthy.clips[:4])
    loud = inject_dataset(few, frame, tmp_path / "loud", per_clip=2, min_signature_db=15.0,
                          progress=False)
    assert 0 < len(loud) < 8  # prop_b of a 10 in prop is far quieter than prop_a
    assert all(float(r["signature_db"]) >= 15.0 for r in _rows(tmp_path / "loud"))


def test_refuses_a_used_folder_and_a_dataset_without_healthy_clips(healthy, quad_a, tmp_path):
    frame = load_airframe(AIRFRAMES / "quad_a.yaml")
    (tmp_path / "used").mkdir()
    (tmp_path / "used" / "x").write_text("x")
    assert main(["inject", "--data", str(quad_a), "--airframe", str(AIRFRAMES / "quad_a.yaml"),
                 "--out", str(tmp_path / "used")]) == 2
    data = load_dataset(quad_a)
    with pytest.raises(UserError, match="no healthy clips"):
        inject_dataset(data.subset(c for c in data.clips if c.label == "faulty"), frame,
                       tmp_path / "none")


def test_balance_weighs_classes_and_evidence_alike(healthy, tmp_path):
    frame = load_airframe(AIRFRAMES / "quad_a.yaml")
    injected = inject_dataset(healthy.subset(healthy.clips[:2]), frame, tmp_path / "i",
                              per_clip=1, progress=False)
    real = healthy.subset(healthy.clips[:3])  # healthy, evidence synthetic here
    both = real.subset(real.clips + injected.clips)
    w = balance_weights(both, ("healthy", "faulty"))
    assert w[:3].sum() == pytest.approx(w[3:].sum())  # 3 healthy weigh as much as 2 faulty


@pytest.mark.slow
def test_finetune_on_every_clip_records_the_evidence(pretrained, healthy, tmp_path, capsys):
    injected = tmp_path / "inj"
    assert main(["inject", "--data", str(healthy.clips[0].source), "--airframe",
                 str(AIRFRAMES / "quad_a.yaml"), "--out", str(injected), "--per-clip", "1",
                 "--min-signature-db", "-100"]) == 0
    out = tmp_path / "tuned.pt"
    assert main(["finetune", "--model", str(pretrained[0]), "--data", healthy.clips[0].source,
                 str(injected), "--out", str(out), "--epochs", "2"]) == 0
    assert "evidence" in capsys.readouterr().out
    record = torch.load(out, weights_only=True)["train_config"]
    assert record["evidence"]["injected"] == {"faulty": len(load_dataset(injected))}
    assert record["evidence"]["synthetic"]["healthy"] == 12  # quad_a: 36 clips, a third healthy
    assert record["pretrained_config"]["evidence"] == {"synthetic": {"faulty": 24, "healthy": 12}}
    # no validation split asked for: every epoch runs
    result = finetune_all(pretrained[0], [injected, healthy.clips[0].source], tmp_path / "n.pt",
                          finetune_config(val_fraction=0.0, epochs=2, progress=False))
    assert result["metrics"]["epochs_run"] == 2 and result["metrics"]["n_val"] == 0


def test_distracted_copies_keep_label_condition_and_evidence(quad_a, tmp_path):
    from diag.recordings.distract import distract_dataset

    data = load_dataset(quad_a)
    few = data.subset(data.clips[:2] + data.clips[-2:])
    made = distract_dataset(few, tmp_path / "d", per_clip=2, seed=3, progress=False)
    assert len(made) == 8
    assert [(c.label, c.condition, c.evidence) for c in made.clips] == \
           [(c.label, c.condition, c.evidence) for c in few.clips for _ in range(2)]
    rows = _rows(tmp_path / "d")
    assert json.loads(rows[0]["distractor"])["kind"] in ("harmonic", "noise")
    assert rows[0]["source_file"] == str(few.clips[0].path)
    assert main(["distract", "--data", str(tmp_path / "d"), "--out", str(tmp_path / "e"),
                 "--per-clip", "1"]) == 0
    assert len(load_dataset(tmp_path / "e")) == 8


@pytest.mark.slow
def test_the_command_says_how_many_faults_it_left_out_and_why(healthy, tmp_path, capsys):
    few = healthy.subset(healthy.clips[:4])
    folder = tmp_path / "few"
    folder.mkdir()
    for c in few.clips:  # manifest paths must lie inside the folder
        shutil.copy(c.path, folder / c.path.name)
    with open(folder / "manifest.csv", "w") as f:
        f.write("path,label\n" + "".join(f"{c.path.name},healthy\n" for c in few.clips))
    out = tmp_path / "loud"
    assert main(["inject", "--data", str(folder), "--airframe", str(AIRFRAMES / "quad_a.yaml"),
                 "--out", str(out), "--min-signature-db", "15"]) == 0
    wrote, left_out = capsys.readouterr().out.splitlines()
    made = len(_rows(out))
    assert f"{made} injected faulty clips of 8 drawn" in wrote
    assert left_out.startswith(f"left out {8 - made} of 8 faults: {8 - made} below "
                               f"--min-signature-db 15")


def test_a_full_disk_names_the_output_folder_not_its_staging(quad_a, tmp_path, capsys,
                                                             monkeypatch):
    import errno

    from diag.recordings import distract

    def full(path, samples, rate):
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr(distract, "write_wav", full)
    out = tmp_path / "e"
    assert main(["distract", "--data", str(quad_a), "--out", str(out), "--per-clip", "1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{out / 'clips'}" in err and ".part" not in err, err
    assert "No space left on device" in err and not out.exists()


def test_any_damage_kind_can_be_injected_from_the_command_line(quad_a, tmp_path, capsys):
    few = tmp_path / "few"
    source = load_dataset(quad_a)
    healthy_clip = next(c for c in source.clips if c.label == "healthy")
    (few / "clips").mkdir(parents=True)
    shutil.copy(healthy_clip.path, few / "clips" / "h.wav")
    (few / "manifest.csv").write_text("path,label\nclips/h.wav,healthy\n")
    out = tmp_path / "kinds"
    assert main(["inject", "--data", str(few), "--airframe", str(AIRFRAMES / "quad_a.yaml"),
                 "--out", str(out), "--per-clip", "2", "--faults", "added_mass",
                 "cracked_blade"]) == 0
    rows = _rows(out)
    assert [r["condition"] for r in rows] == ["added_mass", "cracked_blade"]
    low, high = load_airframe(AIRFRAMES / "quad_a.yaml").severity.added_mass
    assert low <= json.loads(rows[0]["injection"])["severity"] <= high
    assert {c.label for c in load_dataset(out).clips} == {"faulty"}
    assert main(["inject", "--data", str(few), "--airframe", str(AIRFRAMES / "quad_a.yaml"),
                 "--out", str(tmp_path / "bad"), "--faults", "melted"]) == 2
    assert "invalid choice: 'melted'" in capsys.readouterr().err
