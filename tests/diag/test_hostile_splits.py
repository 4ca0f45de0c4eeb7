"""Class 7: splits cannot leak: duplicates by content are merged, conflicting labels refused."""

import shutil

import pytest

from diag.core.data import load_dataset
from propsim.io.errors import UserError


def _copy(quad_a, tmp_path, rows):
    folder = tmp_path / "d"
    shutil.copytree(quad_a / "clips", folder / "clips")
    (folder / "manifest.csv").write_text("path,label\n" + "".join(f"{p},{lab}\n"
                                                                  for p, lab in rows))
    return folder


def test_duplicate_rows_and_copies_are_merged(quad_a, tmp_path, capsys):
    clip = sorted((quad_a / "clips").glob("*healthy*.wav"))[0].name
    folder = _copy(quad_a, tmp_path, [(f"clips/{clip}", "healthy")] * 3)
    shutil.copy(folder / "clips" / clip, folder / "copy.wav")
    with open(folder / "manifest.csv", "a") as handle:
        handle.write("copy.wav,healthy\n")
    assert len(load_dataset(folder)) == 1
    assert "duplicate" in capsys.readouterr().err


def test_same_audio_two_labels_is_refused(quad_a, tmp_path):
    clip = sorted((quad_a / "clips").glob("*healthy*.wav"))[0].name
    folder = _copy(quad_a, tmp_path, [(f"clips/{clip}", "healthy"), (f"clips/{clip}", "faulty")])
    with pytest.raises(UserError, match="same audio"):
        load_dataset(folder)
