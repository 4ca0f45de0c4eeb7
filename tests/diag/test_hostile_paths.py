"""Class 1: paths are confined (airframe names, manifest paths, CSV cells, audio files)."""

import os

import numpy as np
import pytest
import soundfile as sf

from diag.cli import main as diag_main
from propsim.cli import main
from propsim.io.files import escape_cell, unescape_cell
from tests.propsim.hostile import airframe_with, refused


@pytest.mark.parametrize("name", ["../../escape", "/tmp/abs", "a/b", "..", ".hidden", "",
                                  "x" * 200, "nul\x00x", "new\nline"])
def test_airframe_names_are_safe_slugs(tmp_path, capsys, name):
    frame = airframe_with(tmp_path, "name: quad_b", f"name: {name!r}".replace("'", '"')
                          if "\n" not in name and "\x00" not in name else
                          f"name: {name.encode('unicode_escape').decode()!r}".replace("'", '"'))
    refused(capsys, main, ["generate", frame, "--out", tmp_path / "out", "--clips-per-cell",
                           "1", "--duration", "0.2"], "name")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["frame.yaml"]


def _dataset(tmp_path, path_cell):
    folder = tmp_path / "data"
    folder.mkdir()
    sf.write(folder / "a.wav", np.zeros(100, np.float32), 16000)
    (folder / "manifest.csv").write_text(f"path,label\na.wav,healthy\n{path_cell},faulty\n")
    return folder


@pytest.mark.parametrize("cell", ["../outside.wav", "/proc/self/environ", "/etc/passwd",
                                  "clips/../../outside.wav", "."])
def test_manifest_paths_stay_in_the_folder(tmp_path, capsys, untrained, cell):
    (tmp_path / "outside.wav").write_bytes(b"")
    folder = _dataset(tmp_path, cell)
    refused(capsys, diag_main, ["evaluate", "--model", untrained, "--data", folder],
            "line 3")


def test_a_link_out_of_the_folder_is_refused(tmp_path, capsys, untrained):
    folder = _dataset(tmp_path, "link.wav")
    os.symlink("/etc/passwd", folder / "link.wav")
    refused(capsys, diag_main, ["evaluate", "--model", untrained, "--data", folder],
            "outside the dataset folder")


def test_nul_in_a_manifest_is_one_line(tmp_path, capsys, untrained):
    folder = _dataset(tmp_path, "a.wav")
    (folder / "manifest.csv").write_bytes(b"path,label\na.wav\x00,healthy\n")
    refused(capsys, diag_main, ["evaluate", "--model", untrained, "--data", folder], "NUL")


def test_a_byte_order_mark_in_a_manifest_is_accepted(tmp_path):
    from diag.core.data import load_dataset

    folder = _dataset(tmp_path, "a.wav")
    (folder / "manifest.csv").write_bytes(b"\xef\xbb\xbfpath,label\na.wav,healthy\n")
    assert [c.label for c in load_dataset(folder).clips] == ["healthy"]


@pytest.mark.parametrize("cell", ["=HYPERLINK(\"x\")", "+1+1", "-2+3", "@SUM(A1)", "'=x"])
def test_formula_cells_are_escaped_and_read_back(cell):
    assert escape_cell(cell).startswith("'")
    assert unescape_cell(escape_cell(cell)) == cell


@pytest.mark.parametrize("number", ["-3.5", "+2", "-1e-3"])
def test_numbers_are_not_escaped(number):
    assert escape_cell(number) == number


def test_fifos_devices_and_folders_are_not_audio(tmp_path, capsys, untrained):
    fifo = tmp_path / "pipe.wav"
    os.mkfifo(fifo)
    for target in (fifo, "/dev/zero", tmp_path):
        refused(capsys, diag_main, ["predict", "--model", untrained, target],
                "cannot read audio")
