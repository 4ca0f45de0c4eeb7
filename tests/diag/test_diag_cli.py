"""Every bad input: exit status 2 and exactly one line on stderr, never a traceback."""

import json
import shutil

import numpy as np
import pytest
import soundfile as sf

from diag.cli import COMMANDS, main
from propsim.io.console import options_lacking_help


def _one_error_line(capsys, argv, match):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("diag") and "error:" in err, err
    assert match in err, err
    return err


@pytest.fixture
def wavs(tmp_path):
    """Bad audio files: unreadable, empty, NaN, too short."""
    (tmp_path / "garbage.wav").write_bytes(b"RIFF nonsense")
    sf.write(tmp_path / "empty.wav", np.zeros(0, np.float32), 16000, subtype="FLOAT")
    nan = np.zeros(16000, np.float32)
    nan[5] = np.nan
    sf.write(tmp_path / "nan.wav", nan, 16000, subtype="FLOAT")
    sf.write(tmp_path / "short.wav", np.ones(1000, np.float32), 16000, subtype="FLOAT")
    return tmp_path


@pytest.mark.parametrize("name,match", [("garbage.wav", "cannot read audio"),
                                        ("empty.wav", "empty"), ("nan.wav", "NaN"),
                                        ("short.wav", "shorter than one analysis window")])
def test_bad_audio_files(untrained, wavs, capsys, name, match):
    err = _one_error_line(capsys, ["predict", "--model", str(untrained), str(wavs / name)],
                          match)
    assert name in err


@pytest.mark.parametrize("header,match", [("label\nhealthy\n", "no path column"),
                                          ("path\nx.wav\n", "no label column")])
def test_manifest_without_path_or_label(untrained, tmp_path, capsys, header, match):
    (tmp_path / "manifest.csv").write_text(header)
    _one_error_line(capsys, ["evaluate", "--model", str(untrained), "--data", str(tmp_path)],
                    match)


def test_a_class_with_no_clips(quad_a, tmp_path, capsys):
    shutil.copy(quad_a / "clips/quad_a_healthy_low_0000.wav", tmp_path / "h.wav")
    (tmp_path / "manifest.csv").write_text("path,label\nh.wav,healthy\n")
    _one_error_line(capsys, ["pretrain", "--data", str(tmp_path), "--out", str(tmp_path / "m.pt")],
                    "no clips of class 'faulty'")
    assert not (tmp_path / "m.pt").exists()


def test_k_too_large(untrained, quad_b, tmp_path, capsys):
    _one_error_line(capsys, ["finetune", "--model", str(untrained), "--data", str(quad_b),
                             "--shots", "13", "--out", str(tmp_path / "m.pt")],
                    "has only 12 clips")
    assert list(tmp_path.iterdir()) == []


def test_not_a_model_file(quad_a, capsys):
    _one_error_line(capsys, ["evaluate", "--model", str(quad_a / "manifest.csv"),
                             "--data", str(quad_a)], "not a propdiag model file")


def test_usage_errors_are_one_line(capsys):
    _one_error_line(capsys, ["bogus"], "invalid choice")
    _one_error_line(capsys, ["finetune", "--model", "m.pt"], "required")
    _one_error_line(capsys, ["pretrain", "--data", "d", "--out", "m.pt", "--epochs", "x"],
                    "invalid int")


def test_help_lists_the_commands(capsys):
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    assert all(name in out for name in COMMANDS)


def test_evaluate_json_is_one_value_on_stdout(untrained, quad_a_heldout, capsys):
    assert main(["evaluate", "--model", str(untrained), "--data", str(quad_a_heldout),
                 "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["n"] == 27 and "by_thrust" in result


def test_predict_json_and_table(untrained, quad_a_heldout, capsys):
    files = [str(f) for f in sorted((quad_a_heldout / "clips").glob("*.wav"))[:3]]
    assert main(["predict", "--model", str(untrained), *files, "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["path"] for r in rows] == files and {"p_faulty", "predicted"} <= set(rows[0])
    assert main(["predict", "--model", str(untrained), *files]) == 0
    assert len(capsys.readouterr().out.splitlines()) == 3


@pytest.mark.slow
def test_pretrain_and_finetune_commands(quad_a, quad_b, tmp_path, capsys):
    out = tmp_path / "m.pt"
    assert main(["pretrain", "--data", str(quad_a), "--out", str(out), "--epochs", "1",
                 "--model", "paper_cnn", "--seed", "1"]) == 0
    assert "wrote" in capsys.readouterr().out and out.exists()
    assert main(["finetune", "--model", str(out), "--data", str(quad_b), "--shots", "2",
                 "--out", str(tmp_path / "b.pt"), "--head-only", "--epochs", "1"]) == 0
    assert "accuracy on the other 32 clips" in capsys.readouterr().out


def test_without_model_predict_says_in_one_line_it_used_the_shipped_fleet_model(
        quad_a_heldout, capsys):
    files = [str(f) for f in sorted((quad_a_heldout / "clips").glob("*.wav"))[:2]]
    assert main(["predict", *files, "--json"]) == 0
    captured = capsys.readouterr()
    assert [r["path"] for r in json.loads(captured.out)] == files  # stdout: still one JSON value
    assert captured.err.count("\n") == 1, captured.err
    assert "using the shipped fleet model" in captured.err and "propnet_fleet.pt" in captured.err
    assert "never heard your drone" in captured.err and "diag finetune" in captured.err


@pytest.mark.slow
def test_finetune_works_out_of_the_box_from_the_shipped_fleet_model(quad_b, tmp_path, capsys):
    out = tmp_path / "mine.pt"
    assert main(["finetune", "--data", str(quad_b), "--shots", "2", "--out", str(out),
                 "--epochs", "1"]) == 0
    captured = capsys.readouterr()
    assert "using the shipped fleet model" in captured.err
    assert "never heard your drone" not in captured.err  # fine-tuning is the cure, not a risk
    assert "accuracy on the other 32 clips" in captured.out and out.is_file()


def _write(path, samples, rate=16000):
    sf.write(path, np.asarray(samples, np.float32), rate, subtype="FLOAT")
    return str(path)


def test_predict_judges_every_readable_file_and_names_the_rest(untrained, quad_a_heldout,
                                                               tmp_path, capsys):
    good = str(sorted((quad_a_heldout / "clips").glob("*.wav"))[0])
    missing = str(tmp_path / "missing.wav")
    silent = _write(tmp_path / "silent.wav", np.zeros(32000))
    hiss = _write(tmp_path / "hiss.wav", 0.1 * np.random.default_rng(0).standard_normal(32000))
    assert main(["predict", "--model", str(untrained), good, missing, silent, hiss]) == 2
    captured = capsys.readouterr()
    out = captured.out.splitlines()
    assert len(out) == 2 and out[0].endswith(good) and "p_faulty" in out[0]
    assert "no rotor heard: no tone" in out[1]  # heard noise, but no rotor: no verdict
    errors = captured.err.splitlines()
    assert errors[0].startswith("diag: error: ") and "missing.wav" in errors[0]
    assert "silent.wav" in errors[1] and "silent" in errors[1]  # nothing to judge at all
    assert errors[-1] == "diag: error: 2 of 4 files could not be judged"
    assert main(["predict", "--model", str(untrained), good, hiss, "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert rows[0]["predicted"] in ("healthy", "faulty") and rows[1]["predicted"] is None


def test_rpm_refuses_silence_and_toneless_noise(tmp_path, capsys):
    silent = _write(tmp_path / "silent.wav", np.zeros(16000))
    hiss = _write(tmp_path / "hiss.wav", 0.1 * np.random.default_rng(0).standard_normal(16000))
    for path, reason in ((silent, "silent"), (hiss, "no tone stands out")):
        _one_error_line(capsys, ["rpm", path, "--blades", "2"],
                        f"no rotor heard, so no rpm: {reason}")



def test_every_subcommand_and_option_explains_itself():
    from diag.cli import build_parser

    assert options_lacking_help(build_parser()) == []

@pytest.mark.slow
def test_finetune_can_tune_on_stream_windows_in_the_same_command(untrained, quad_b, tmp_path,
                                                                   capsys):
    from diag.core.model_file import load_model

    out = tmp_path / "b.pt"
    assert main(["finetune", "--model", str(untrained), "--data", str(quad_b), "--shots", "2",
                 "--out", str(out), "--epochs", "1", "--stream-windows", "quad_b",
                 "--stream-clips", "6"]) == 0
    printed = capsys.readouterr().out
    assert "tuned" in printed and "6 stream windows per class" in printed
    rows = (tmp_path / "b.pt.stream_windows" / "manifest.csv").read_text().splitlines()
    assert len(rows) == 1 + 12  # header, 6 healthy and 6 faulty windows
    tuned = load_model(out)
    assert "b.pt.stream_windows" in json.dumps(tuned.train_config)  # the last tuning was on them


@pytest.mark.slow
def test_finetune_noise_names_the_noise_it_mixed(untrained, quad_b, tmp_path, capsys):
    assert main(["finetune", "--model", str(untrained), "--data", str(quad_b), "--shots", "2",
                 "--out", str(tmp_path / "b.pt"), "--head-only", "--epochs", "1",
                 "--noise", "synthetic", "--noise-snr", "0,10"]) == 0
    assert "noise mixed into a copy of every training clip: synthetic" in capsys.readouterr().out


def test_finetune_noise_refuses_an_empty_folder_and_a_range_that_is_not_one(untrained, quad_b,
                                                                            tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert main(["finetune", "--model", str(untrained), "--data", str(quad_b), "--shots", "2",
                 "--out", str(tmp_path / "c.pt"), "--noise", str(tmp_path / "empty")]) == 2
    assert "empty" in capsys.readouterr().err and not (tmp_path / "c.pt").exists()
    assert main(["finetune", "--model", str(untrained), "--data", str(quad_b), "--shots", "2",
                 "--out", str(tmp_path / "d.pt"), "--noise", "synthetic",
                 "--noise-snr", "9,1"]) == 2
    assert "noise-snr" in capsys.readouterr().err


def test_inject_without_min_signature_db_keeps_every_fault_and_says_so(quad_a, tmp_path, capsys):
    from diag.core.data import load_dataset
    from propsim.datasets.airframe import AIRFRAMES

    data = load_dataset(quad_a)
    healthy = [c for c in data.clips if c.label == "healthy"][:2]
    folder = tmp_path / "few"
    folder.mkdir()
    for c in healthy:  # manifest paths must lie inside the folder
        shutil.copy(c.path, folder / c.path.name)
    (folder / "manifest.csv").write_text(
        "path,label\n" + "".join(f"{c.path.name},healthy\n" for c in healthy))
    assert main(["inject", "--data", str(folder), "--airframe", str(AIRFRAMES / "quad_a.yaml"),
                 "--out", str(tmp_path / "inj"), "--per-clip", "1"]) == 0  # no threshold: None
    captured = capsys.readouterr()
    assert captured.err == ""
    assert "injected faulty clips of 2 drawn" in captured.out.splitlines()[0]
    assert "None" not in captured.out
