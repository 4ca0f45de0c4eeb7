"""diag import: every format, rate, channel count, length and labelling the importer accepts,
from files synthesised here, and the files it must skip."""

import csv
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf
import yaml

from diag.cli import main
from diag.core.data import load_dataset
from diag.recordings.importer import Settings, clip_starts, import_recordings, kaist_fields


def _tone(seconds, rate, channels=1, hz=170.0):
    t = np.arange(int(seconds * rate)) / rate
    mono = 0.1 * np.sin(2 * np.pi * hz * t) + 0.01 * np.sin(2 * np.pi * 3 * hz * t)
    return np.stack([mono * (1 + 0.1 * c) for c in range(channels)], axis=1).squeeze()


def _manifest(folder):
    with open(folder / "manifest.csv", newline="") as handle:
        return list(csv.DictReader(handle))


@pytest.fixture
def mixed(tmp_path):
    """healthy/ and faulty/ folders with every format, a broken, an empty and a silent file."""
    src = tmp_path / "src"
    (src / "healthy").mkdir(parents=True)
    (src / "faulty" / "deeper").mkdir(parents=True)
    sf.write(src / "healthy" / "a_8k.wav", _tone(1.0, 8000), 8000, subtype="PCM_16")
    sf.write(src / "healthy" / "b_stereo_44k.wav", _tone(13.0, 44100, channels=2), 44100)
    sf.write(src / "healthy" / "c_broken.wav", _tone(1.0, 16000), 16000)
    (src / "healthy" / "c_broken.wav").write_bytes(b"RIFF\x00\x00garbage")  # the broken one
    sf.write(src / "healthy" / "d.ogg", _tone(1.0, 48000), 48000, format="OGG")
    sf.write(src / "faulty" / "e_flac_inside.wav", _tone(1.0, 48000), 48000, format="FLAC")
    sf.write(src / "faulty" / "f_empty.wav", np.zeros(0), 16000)
    sf.write(src / "faulty" / "deeper" / "g_silent.flac", np.zeros(16000), 16000)
    sf.write(src / "faulty" / "deeper" / "h_short.wav", _tone(0.05, 16000), 16000)
    (src / "notes.txt").write_text("not audio, ignored inside a folder")
    return src


def test_folders_formats_rates_channels(mixed, tmp_path, capsys):
    out = tmp_path / "ds"
    assert main(["import", str(mixed), "--out", str(out)]) == 0
    captured = capsys.readouterr()
    rows = _manifest(out)
    sources = [r["source_file"].split("/")[-1] for r in rows]
    # 13 s of stereo 44.1 kHz is two 6 s clips; the short files are one clip each.
    assert sources == ["e_flac_inside.wav", "a_8k.wav", "b_stereo_44k.wav", "b_stereo_44k.wav",
                       "d.ogg"]
    assert [r["label"] for r in rows] == ["faulty"] + ["healthy"] * 4
    assert [r["source_rate"] for r in rows] == ["48000", "8000", "44100", "44100", "48000"]
    assert [r["start_s"] for r in rows] == ["0.0", "0.0", "0.0", "6.0", "0.0"]
    for row in rows:
        info = sf.info(out / row["path"])
        assert (info.samplerate, info.channels, info.subtype) == (16000, 1, "FLOAT")
        assert float(row["duration_s"]) == pytest.approx(info.frames / 16000)
    summary = captured.out.splitlines()[-1]  # the skips in one line, each in dataset.yaml
    assert summary.startswith("left out 4 of 8 files: ") and "dataset.yaml" in summary
    assert captured.err == ""
    described = yaml.safe_load((out / "dataset.yaml").read_text())
    assert described["clips"] == 5 and len(described["skipped"]) == 4
    assert sorted(Path(d["file"]).name for d in described["skipped"]) == [
        "c_broken.wav", "f_empty.wav", "g_silent.flac", "h_short.wav"]
    assert len(load_dataset(out)) == 5  # diag reads it back
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".part")]


def test_output_is_deterministic(mixed, tmp_path):
    first, second = tmp_path / "one", tmp_path / "two"
    for out in (first, second):
        import_recordings([str(mixed)], out, Settings(clip_seconds=2.0, overlap=0.5),
                          log=open("/dev/null", "w"))
    names = sorted(p.relative_to(first) for p in first.rglob("*") if p.is_file())
    assert names == sorted(p.relative_to(second) for p in second.rglob("*") if p.is_file())
    for name in names:
        assert (first / name).read_bytes() == (second / name).read_bytes(), name


def test_clip_cutting_with_overlap():
    assert clip_starts(10 * 16000, 4.0, 0.0) == [0, 64000]  # the 2 s tail is dropped
    assert clip_starts(10 * 16000, 4.0, 0.5) == [0, 32000, 64000, 96000]
    assert clip_starts(3000, 4.0, 0.5) == [0]  # short: kept whole


def test_label_for_all_and_csv(tmp_path):
    src = tmp_path / "rec"
    src.mkdir()
    for name in ("one.wav", "two.flac", "three.wav"):
        sf.write(src / name, _tone(0.5, 22050), 22050)
    out = tmp_path / "all"
    assert main(["import", str(src), "--out", str(out), "--label", "faulty"]) == 0
    assert {r["label"] for r in _manifest(out)} == {"faulty"}
    assert {r["airframe"] for r in _manifest(out)} == {"rec"}

    (tmp_path / "labels.csv").write_text("path,label\nrec/one.wav,healthy\nrec/two.flac,faulty\n")
    out = tmp_path / "listed"
    assert main(["import", str(src), "--out", str(out), "--labels",
                 str(tmp_path / "labels.csv")]) == 0
    rows = _manifest(out)
    assert [(r["source_file"].split("/")[-1], r["label"]) for r in rows] == [
        ("one.wav", "healthy"), ("two.flac", "faulty")]  # three.wav is not listed: skipped


def test_kaist_names(tmp_path, capsys):
    src = tmp_path / "kaist"
    src.mkdir()
    names = ["A_front_N_mic1_snr=10.wav", "A_cw_PC3_mic1_snr=12.wav", "B_left_MF2_mic2_snr=15.wav",
             "nonsense.wav"]
    for name in names:
        sf.write(src / name, _tone(0.5, 16000), 16000)
    out = tmp_path / "without"
    assert main(["import", str(src), "--out", str(out), "--layout", "kaist"]) == 0
    rows = _manifest(out)
    assert [(r["airframe"], r["label"], r["condition"], r["faulty_rotor"]) for r in rows] == [
        ("A", "faulty", "prop_cut", "3"), ("A", "healthy", "healthy", "")]
    assert "left out 2 of 4 files" in capsys.readouterr().out
    skipped = yaml.safe_load((out / "dataset.yaml").read_text())["skipped"]
    assert [Path(d["file"]).name for d in skipped] == names[2:]
    out = tmp_path / "with"
    assert main(["import", str(src), "--out", str(out), "--layout", "kaist",
                 "--include-motor-faults"]) == 0
    assert [r["condition"] for r in _manifest(out)] == ["prop_cut", "healthy", "motor_fault"]
    assert kaist_fields("C_ccw_PC1_x.wav")["faulty_rotor"] == 1


def _one_error_line(capsys, argv, match):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "error:" in err and match in err, err
    return err


def test_errors(tmp_path, capsys):
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "x.wav").write_bytes(b"not audio")
    _one_error_line(capsys, ["import", str(tmp_path / "nope"), "--out", str(tmp_path / "o")],
                    "no such file or folder")
    capsys.readouterr()
    assert main(["import", str(bad), "--out", str(tmp_path / "o"), "--label", "healthy"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err == [f"diag: error: {bad}: no usable audio found; left out 1 of 1 audio files: "
                   f"1 cannot read audio"]
    assert not (tmp_path / "o").exists()
    _one_error_line(capsys, ["import", str(bad), "--out", str(tmp_path / "o"), "--label",
                             "broken"], "invalid choice")
    _one_error_line(capsys, ["import", str(bad), "--out", str(tmp_path / "o"),
                             "--clip-seconds", "0.01"], "clip-seconds")
    _one_error_line(capsys, ["import", str(bad), "--out", str(tmp_path / "o"), "--overlap", "1"],
                    "overlap")
    _one_error_line(capsys, ["import", str(bad), "--out", str(bad)], "not empty")


def test_a_rerun_keeps_the_same_import_and_refuses_another(mixed, tmp_path, capsys):
    out = tmp_path / "ds"
    assert main(["import", str(mixed), "--out", str(out)]) == 0
    before = (out / "manifest.csv").read_bytes()
    capsys.readouterr()
    assert main(["import", str(mixed), "--out", str(out)]) == 0
    assert "already holds this import (5 clips" in capsys.readouterr().out
    assert (out / "manifest.csv").read_bytes() == before
    _one_error_line(capsys, ["import", str(mixed), "--out", str(out), "--clip-seconds", "2"],
                    f"remove it (rm -r {out}) to import again")


def test_files_without_a_label_are_one_error_line(tmp_path, capsys):
    src = tmp_path / "unlabelled"
    src.mkdir()
    for i in range(5):
        sf.write(src / f"flight{i}.wav", _tone(1.0, 16000), 16000)
    err = _one_error_line(capsys, ["import", str(src), "--out", str(tmp_path / "o")],
                          "no usable audio found; left out 5 of 5 audio files: 5 ")
    assert "flight0" not in err
