import shutil
from pathlib import Path

import numpy as np
import pytest

from diag.core.data import (
    CLASS_SETS,
    Clip,
    Dataset,
    check_classes,
    load_dataset,
    load_datasets,
    select_shots,
    split_counts,
    split_fraction,
    targets,
)
from propsim.io.errors import UserError

BINARY, THREE = CLASS_SETS["binary"], CLASS_SETS["three"]


def _manifest(folder, text):
    folder.mkdir(exist_ok=True)
    (folder / "manifest.csv").write_text(text)
    return folder


def test_reads_a_generated_dataset(quad_a):
    ds = load_dataset(quad_a)
    assert len(ds) == 36 and ds.has("thrust") and ds.has("condition")
    assert all(c.path.is_file() and c.path.is_absolute() for c in ds.clips)
    assert np.bincount(targets(ds, BINARY)).tolist() == [12, 24]
    assert np.bincount(targets(ds, THREE)).tolist() == [12, 12, 12]


def test_a_real_dataset_needs_only_path_and_label(tmp_path, quad_a):
    shutil.copy(quad_a / "clips" / "quad_a_healthy_low_0000.wav", tmp_path / "h.wav")
    shutil.copy(quad_a / "clips" / "quad_a_prop_a_low_0000.wav", tmp_path / "f.wav")
    ds = load_dataset(_manifest(tmp_path, "path,label\nh.wav,healthy\nf.wav,Faulty\n"))
    assert [c.label for c in ds.clips] == ["healthy", "faulty"] and ds.columns == ()
    with pytest.raises(UserError, match="condition"):
        targets(ds, THREE)


@pytest.mark.parametrize("header", ["label\nhealthy\n", "path\na.wav\n"])
def test_manifest_without_path_or_label(tmp_path, header):
    with pytest.raises(UserError, match="manifest has no (path|label) column"):
        load_dataset(_manifest(tmp_path / "d", header))


def test_missing_manifest_file_and_bad_label(tmp_path):
    with pytest.raises(UserError, match="no such manifest"):
        load_dataset(tmp_path)
    with pytest.raises(UserError, match="does not exist"):
        load_dataset(_manifest(tmp_path / "m", "path,label\nnope.wav,healthy\n"))
    with pytest.raises(UserError, match="line 2: label 'broken'"):
        load_dataset(_manifest(tmp_path / "b", "path,label\nnope.wav,broken\n"))


def test_a_class_with_no_clips(tmp_path, quad_a):
    shutil.copy(quad_a / "clips" / "quad_a_healthy_low_0000.wav", tmp_path / "h.wav")
    ds = load_dataset(_manifest(tmp_path, "path,label\nh.wav,healthy\n"))
    with pytest.raises(UserError, match="no clips of class 'faulty'"):
        check_classes(ds, BINARY)


def test_split_counts_is_stratified_disjoint_and_seeded(quad_a):
    ds = load_dataset(quad_a)
    train, val, test = split_counts(ds, [6, 3, None], BINARY, seed=5)
    assert np.bincount(targets(train, BINARY)).tolist() == [6, 6]
    assert np.bincount(targets(val, BINARY)).tolist() == [3, 3]
    assert np.bincount(targets(test, BINARY)).tolist() == [3, 15]
    paths = [{c.path for c in part.clips} for part in (train, val, test)]
    assert not (paths[0] & paths[1]) and not (paths[0] & paths[2]) and not (paths[1] & paths[2])
    assert split_counts(ds, [6, 3, None], BINARY, seed=5)[0].clips == train.clips
    assert split_counts(ds, [6, 3, None], BINARY, seed=6)[0].clips != train.clips
    with pytest.raises(UserError, match="has 12 clips, but 20 are asked for"):
        split_counts(ds, [10, 10], BINARY, seed=0)


@pytest.mark.slow
def test_split_fraction_holds_out_every_folder_and_class(quad_a, quad_b):
    ds = load_datasets([quad_a, quad_b])
    rest, held = split_fraction(ds, 0.25, BINARY, seed=0)
    assert len(rest) + len(held) == 72
    for source in {c.source for c in ds.clips}:
        labels = [c.label for c in held.clips if c.source == source]
        assert labels.count("healthy") == 3 and labels.count("faulty") == 6


def _fleet_and_drone() -> Dataset:
    """Clips (no files needed to split) of a ten-member fleet folder and a one-airframe one."""
    clips = [Clip(Path(f"/fleet/{a}_{label}_{i}.wav"), label, airframe=f"member_{a}",
                  source="/fleet") for a in range(10) for label in BINARY for i in range(3)]
    clips += [Clip(Path(f"/drone/{label}_{i}.wav"), label, airframe="mine", source="/drone")
              for label in BINARY for i in range(5)]
    return Dataset("both", tuple(clips), ("airframe",))


def test_whole_airframe_validation_never_shares_a_fleet_member_with_training():
    data = _fleet_and_drone()
    rest, held = split_fraction(data, 0.2, BINARY, seed=4, whole_airframes=True)
    members = lambda part: {c.airframe for c in part.clips if c.source == "/fleet"}  # noqa: E731
    assert len(members(held)) == 2 and not members(held) & members(rest)
    assert len(rest) + len(held) == len(data)
    # a folder of one airframe still holds out a fifth of each class, clip by clip
    assert sorted(c.label for c in held.clips if c.source == "/drone") == [
        "faulty", "healthy"]
    assert split_fraction(data, 0.2, BINARY, 4, True) == (rest, held)  # seeded
    assert members(split_fraction(data, 0.2, BINARY, 5, True)[1]) != members(held)


def test_whole_airframe_validation_changes_nothing_without_a_fleet(quad_a, quad_b):
    ds = load_datasets([quad_a, quad_b])
    assert split_fraction(ds, 0.25, BINARY, 0, True) == split_fraction(ds, 0.25, BINARY, 0)


def test_k_shots_per_class(quad_a):
    ds = load_dataset(quad_a)
    shots, rest = select_shots(ds, 5, BINARY, seed=1)
    assert np.bincount(targets(shots, BINARY)).tolist() == [5, 5] and len(rest) == 26
    with pytest.raises(UserError,
                       match="13 shots per class asked for, but class 'healthy' has only 12"):
        select_shots(ds, 13, BINARY, seed=1)
    with pytest.raises(UserError, match="at least 1"):
        select_shots(ds, 0, BINARY, seed=1)
