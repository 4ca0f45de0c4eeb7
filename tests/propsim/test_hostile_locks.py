"""Class 6: folders are locked; a resume checks every row against dataset.yaml."""

import json

import pytest

from propsim.cli import main
from propsim.io.lock import exclusive_lock
from tests.propsim.hostile import QUAD_B, refused

ARGS = ["--clips-per-cell", "1", "--duration", "0.2"]


def test_a_second_writer_is_refused(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    with exclusive_lock(out, str(out)):
        refused(capsys, main, ["generate", QUAD_B, "--out", out, *ARGS],
                "another run is writing")
    assert not (out / "dataset.yaml").exists()


def test_a_staged_folder_is_locked_too(tmp_path):
    import pytest

    from propsim.io.dataset_folder import new_dataset_folder
    from propsim.io.errors import UserError

    with new_dataset_folder(tmp_path / "d"):
        with pytest.raises(UserError, match="another run"):
            with new_dataset_folder(tmp_path / "d"):
                pass


@pytest.mark.slow
def test_resume_refuses_rows_of_another_seed(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["generate", str(QUAD_B), "--out", str(out), *ARGS]) == 0
    row_file = sorted((out / "clips").glob("*.json"))[0]
    row = json.loads(row_file.read_text())
    row["seed"] += 1
    row_file.write_text(json.dumps(row))
    refused(capsys, main, ["generate", QUAD_B, "--out", out, *ARGS], "does not match")


def test_a_folder_that_is_not_a_dataset_is_not_written(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("mine")
    refused(capsys, main, ["generate", QUAD_B, "--out", tmp_path, *ARGS], "no dataset.yaml")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]


def test_a_finished_generate_leaves_only_its_contract(tmp_path):
    out = tmp_path / "out"
    assert main(["generate", str(QUAD_B), "--out", str(out), *ARGS]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["clips", "dataset.yaml", "manifest.csv"]
    assert not [p for p in (out / "clips").iterdir() if p.name.startswith(".")]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # nothing beside it either


def test_a_resume_removes_the_lock_file_older_releases_left(tmp_path):
    out = tmp_path / "out"
    assert main(["generate", str(QUAD_B), "--out", str(out), *ARGS]) == 0
    (out / ".propsim.lock").touch()
    assert main(["generate", str(QUAD_B), "--out", str(out), *ARGS]) == 0
    assert not (out / ".propsim.lock").exists()


def test_a_staged_folder_leaves_no_lock_beside_it(tmp_path):
    from propsim.io.dataset_folder import new_dataset_folder

    with new_dataset_folder(tmp_path / "d") as staging:
        (staging / "manifest.csv").write_text("path,label\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d"]
    assert sorted(p.name for p in (tmp_path / "d").iterdir()) == ["clips", "manifest.csv"]


def test_a_staged_folder_that_fails_leaves_nothing(tmp_path):
    from propsim.io.dataset_folder import new_dataset_folder

    with pytest.raises(RuntimeError):
        with new_dataset_folder(tmp_path / "d"):
            raise RuntimeError("the maker failed")
    assert list(tmp_path.iterdir()) == []
