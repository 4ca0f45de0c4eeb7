import json

import pytest
import soundfile as sf

from propsim.cli import main
from propsim.datasets.airframe import AIRFRAMES

QUAD_A = str(AIRFRAMES / "quad_a.yaml")


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_render_writes_the_clip_and_its_recipe_with_per_rotor_rpm(tmp_path, capsys):
    wav = tmp_path / "clip.wav"
    code, _, _ = run(capsys, "render", QUAD_A, "--condition", "prop_a", "--thrust", "high",
                     "--seed", 3, "--duration", 1, "--fault-onset", 0.5, "--out", wav)
    assert code == 0
    sidecar = json.loads(wav.with_suffix(".json").read_text())
    samples, fs = sf.read(wav, dtype="float32")
    assert fs == 16000 and len(samples) == 16000 and sf.info(wav).subtype == "FLOAT"
    assert len(sidecar["rotor_rpm"]) == 4 and sidecar["faulty_rotor"] in range(4)
    assert sidecar["fault"]["onset_s"] == 0.5 and sidecar["seed"] == 3


def test_render_a_healthy_clip_has_no_faulty_rotor(tmp_path, capsys):
    wav = tmp_path / "h.wav"
    assert run(capsys, "render", QUAD_A, "--condition", "healthy", "--thrust", "low",
               "--duration", 0.5, "--out", wav)[0] == 0
    assert json.loads(wav.with_suffix(".json").read_text())["faulty_rotor"] is None


def test_same_seed_same_bytes_from_the_command_line(tmp_path, capsys):
    for name in ("a.wav", "b.wav"):
        run(capsys, "render", QUAD_A, "--condition", "prop_b", "--thrust", "medium", "--seed", 9,
            "--duration", 0.5, "--out", tmp_path / name)
    assert (tmp_path / "a.wav").read_bytes() == (tmp_path / "b.wav").read_bytes()


def test_generate_from_the_command_line(tmp_path, capsys):
    code, out, _ = run(capsys, "generate", QUAD_A, "--out", tmp_path / "ds", "--clips-per-cell", 1,
                       "--duration", 0.25)
    assert code == 0 and "manifest.csv" in out
    assert len((tmp_path / "ds" / "manifest.csv").read_text().splitlines()) == 10


@pytest.mark.parametrize("args, expected", [
    (["render", QUAD_A, "--condition", "prop_c", "--thrust", "low", "--out", "{tmp}/x.wav"],
     "unknown condition 'prop_c'"),
    (["render", QUAD_A, "--condition", "healthy", "--thrust", "max", "--out", "{tmp}/x.wav"],
     "unknown thrust level 'max'"),
    (["render", QUAD_A, "--condition", "healthy", "--thrust", "low", "--duration", "0",
      "--out", "{tmp}/x.wav"], "duration: must lie between"),
    (["render", QUAD_A, "--condition", "prop_a", "--thrust", "low", "--fault-onset", "9",
      "--out", "{tmp}/x.wav"], "fault onset: must lie inside the clip"),
    (["render", QUAD_A, "--condition", "prop_a", "--thrust", "low", "--damaged-length-in", "10.5",
      "--out", "{tmp}/x.wav"], "damaged length: must be shorter than the healthy 10.0 in"),
    (["render", QUAD_A, "--condition", "healthy", "--thrust", "low",
      "--out", "{tmp}/missing/x.wav"], "output folder does not exist"),
    (["generate", "{tmp}/nope.yaml", "--out", "{tmp}/ds"], "nope.yaml: cannot read"),
    (["generate", "{tmp}/bad.yaml", "--out", "{tmp}/ds"],
     "bad.yaml: rotors.count: expected an integer"),
    (["generate", QUAD_A, "--out", "{tmp}/file.txt/ds"], "cannot write the output folder"),
    (["generate", QUAD_A, "--out", "{tmp}/ds", "--clips-per-cell", "0"], "clips-per-cell"),
    (["generate", QUAD_A, "--out", "{tmp}/ds", "--clips-per-cell", "many"],
     "expected a number or condition=number pairs"),
])
def test_bad_input_is_one_line_on_stderr_and_exit_status_2(tmp_path, capsys, args, expected):
    (tmp_path / "bad.yaml").write_text(
        (AIRFRAMES / "quad_a.yaml").read_text().replace("count: 4", "count: four"))
    (tmp_path / "file.txt").write_text("")
    argv = [a.replace("{tmp}", str(tmp_path)) for a in args]
    try:
        code, out, err = run(capsys, *argv)
    except SystemExit as exit_:  # argparse's own errors exit directly
        code, (out, err) = exit_.code, capsys.readouterr()
    assert code == 2
    assert expected in err and len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err and out == ""
    assert not (tmp_path / "x.wav").exists()


def test_every_subcommand_and_option_explains_itself():
    from propsim.cli import build_parser
    from propsim.io.console import options_lacking_help

    parser = build_parser()
    assert "`" not in parser.description and "fit" in parser.format_help()
    assert options_lacking_help(parser) == []
