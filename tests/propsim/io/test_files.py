"""Atomic writes: a failed write leaves nothing and names the file the user asked for."""

import errno

import matplotlib
import pytest

from propsim.io.console import os_error_line
from propsim.io.files import atomic_path, write_figure, write_json, write_text

matplotlib.use("Agg")


def _no_leftovers(folder):
    return not any(p.name.endswith(".part") for p in folder.rglob("*"))


def test_a_missing_folder_names_the_destination(tmp_path):
    target = tmp_path / "missing" / "report.json"
    with pytest.raises(FileNotFoundError) as caught:
        write_json(target, {"a": 1})
    assert caught.value.filename == str(target)
    assert ".part" not in os_error_line(caught.value)


def test_a_failed_rename_names_the_destination_and_leaves_nothing(tmp_path):
    target = tmp_path / "watch.png"
    (target / "inside").mkdir(parents=True)  # a folder in the way: the rename must fail
    with pytest.raises(OSError) as caught:
        write_text(target, "x")
    assert caught.value.filename == str(target)
    assert _no_leftovers(tmp_path)


def test_a_full_disk_during_the_write_names_the_destination(tmp_path):
    target = tmp_path / "model.pt"
    with pytest.raises(OSError) as caught, atomic_path(target):
        raise OSError(errno.ENOSPC, "No space left on device")  # what write() raises
    assert caught.value.errno == errno.ENOSPC
    assert os_error_line(caught.value).startswith(f"{target}: No space left on device")
    assert _no_leftovers(tmp_path) and not target.exists()


def test_an_error_about_another_file_is_left_as_it_is(tmp_path):
    other = tmp_path / "input.wav"
    with pytest.raises(FileNotFoundError) as caught, atomic_path(tmp_path / "out.json"):
        open(other)
    assert caught.value.filename == str(other)


def test_a_figure_is_written_whole_in_the_suffix_format(tmp_path):
    import matplotlib.pyplot as plt

    fig = plt.figure()
    try:
        path = write_figure(fig, tmp_path / "plot.png", dpi=20)
    finally:
        plt.close(fig)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert _no_leftovers(tmp_path)


def test_an_error_inside_a_staging_folder_names_the_destination():
    from pathlib import Path

    from propsim.io.files import shown_at

    staging, out = Path("/data/.set.x1y2.part"), Path("/data/set")
    full = OSError(errno.ENOSPC, "No space left on device", str(staging / "clips" / "a.wav"))
    named = shown_at(full, staging, out)
    assert named.errno == errno.ENOSPC and named.filename == str(out / "clips" / "a.wav")
    assert os_error_line(named).startswith(f"{out / 'clips' / 'a.wav'}: No space left")
    assert shown_at(full, staging, Path("/m.onnx"), whole=True).filename == "/m.onnx"
    moved = shown_at(OSError(errno.EXDEV, "cross-device", str(staging), None, str(out)),
                     staging, out)
    assert (moved.filename, moved.filename2) == (str(out), str(out))
    other = OSError(errno.ENOSPC, "No space left on device", "/elsewhere/x")
    assert shown_at(other, staging, out) is other


def test_a_full_disk_while_a_dataset_is_staged_names_the_dataset_and_leaves_nothing(tmp_path):
    from propsim.io.dataset_folder import new_dataset_folder

    out = tmp_path / "set"
    with pytest.raises(OSError) as caught, new_dataset_folder(out) as staging:
        write_text(staging / "clips" / "a.json", "{}")  # fine
        with atomic_path(staging / "clips" / "b.wav"):
            raise OSError(errno.ENOSPC, "No space left on device")  # what write() raises
    line = os_error_line(caught.value)
    assert line.startswith(f"{out / 'clips' / 'b.wav'}: No space left on device"), line
    assert ".part" not in line
    assert list(tmp_path.iterdir()) == []  # no staging folder, no half dataset
