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
    with exclusive_lock(out / ".propsim.lock", str(out)):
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
