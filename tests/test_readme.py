"""The README stays true: CI runs its set-up and test blocks, and its enrolment tour, example
sequence and Python snippet run top to bottom (at tiny sizes) exactly as written there."""

import importlib.util
import re
import shlex
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("readme_blocks", ROOT / "scripts/readme_blocks.py")
readme_blocks = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(readme_blocks)

CPU_TORCH = "pip install torch==2.13.0 --index-url https://download.pytorch.org/whl/cpu"

# Sizes only, and the criterion so few flights allow: the same commands, small enough for a
# test (regex -> replacement).
TINY = [(r"--clips-per-cell \d+", "--clips-per-cell 2"), (r"--duration 3\b", "--duration 1.2"),
        (r"--shots \d+", "--shots 2"), (r"(--stream-windows \S+)", r"\1 --stream-clips 4"),
        # two flights can show no false-alarm rate: the tiny calibration takes it as it is
        (r"--episodes \d+",
         "--episodes 2 --calibration-episodes 2 --calibrate-by rate --flight-s 4"),
        (r"^(diag (pretrain|finetune) .*)$", r"\1 --epochs 1")]
# The enrolment tour's: shorter flights (still over the 10 s of rotor that enrol needs), and
# synthetic noise copies, so the test never reads ../shared/realdata.
ENROL_TINY = [(r"--duration 20\b", "--duration 5"), (r"--fault-onset 5\b", "--fault-onset 2"),
              (r"^(diag enroll .*)$", r"\1 --noise synthetic")]


def test_setup_installs_cpu_torch_before_propdiag_and_ci_runs_both_blocks():
    setup = readme_blocks.readme_block("setup")
    steps = [s.strip() for s in setup.split("&&")]
    assert steps[0] == "python3 -m venv .venv" and steps[-1] == "diag run"
    assert steps.index(CPU_TORCH) < steps.index("pip install -e .")
    ci = (ROOT / ".ci" / "run").read_text()
    assert "readme_blocks.py setup" in ci and "readme_blocks.py test" in ci
    assert "setup=${" not in ci  # run as written: no substitution
    assert readme_blocks.readme_block("test") == 'pip install -e ".[dev]" && ruff check . && pytest'


def tiny(command: str, rules=TINY) -> str:
    for pattern, replacement in rules:
        command = re.sub(pattern, replacement, command)
    return command


@pytest.mark.slow
def test_the_readme_sequence_and_snippet_run_top_to_bottom(tmp_path, monkeypatch, capsys):
    from diag.cli import main as diag_main
    from propsim.cli import main as propsim_main

    monkeypatch.chdir(tmp_path)  # a fresh clone: nothing made yet
    programs = {"diag": diag_main, "propsim": propsim_main}
    for command in readme_blocks.commands(readme_blocks.readme_block("sequence")):
        argv = shlex.split(tiny(command))
        assert programs[argv[0]](argv[1:]) == 0, command
    out = capsys.readouterr().out
    assert "calibrated by diag latency" in out  # watch used what latency chose
    assert {p.name for p in (tmp_path / "work" / "figures").iterdir()} == {
        "confusion.png", "operating_curve.png", "delay_by_severity.png", "watch.png"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["work"]  # nothing else left behind

    snippet = readme_blocks.readme_block("snippet").replace("flight_s=30.0", "flight_s=4.0")
    exec(compile(snippet, "README snippet", "exec"), {})
    assert capsys.readouterr().out.split()[0] in ("true_alarm", "false_alarm", "missed",
                                                  "correct_rejection")


@pytest.mark.slow
def test_the_readme_enrolment_tour_runs_top_to_bottom(tmp_path, monkeypatch, capsys):
    from diag.cli import main as diag_main
    from propsim.cli import main as propsim_main

    monkeypatch.chdir(tmp_path)  # a fresh clone: nothing made yet
    programs = {"diag": diag_main, "propsim": propsim_main}
    for command in readme_blocks.commands(readme_blocks.readme_block("enrol")):
        argv = shlex.split(tiny(command, ENROL_TINY))
        if argv[0] == "mkdir":  # the one shell command of the tour
            assert argv[1] == "-p", command
            for folder in argv[2:]:
                Path(folder).mkdir(parents=True, exist_ok=True)
            continue
        assert programs[argv[0]](argv[1:]) == 0, command
    out = capsys.readouterr().out
    assert "enrolled on" in out and "later_healthy.wav" in out and "later_broken.wav" in out
    assert "calibrated by diag enroll" in out  # watch used the alarm enrol set
    enrol = tmp_path / "work" / "enrol"
    assert {"my_drone.pt", "my_drone.detector.json", "my_drone.enrolment.md",
            "my_drone.enrolment.png"} <= {p.name for p in enrol.iterdir()}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["work"]  # nothing else left behind
