"""diag export's scratch lives beside the output, hidden, and is gone after a success, a
failure or a kill (the next export to the same output removes what a kill left); nothing is
ever made in the system temporary folder."""

import os
import signal
import subprocess
import sys
import tempfile
import time

import pytest

from diag.cli import main

pytest.importorskip("onnx")
pytest.importorskip("onnxruntime")

from diag.core import onnx_export  # noqa: E402


@pytest.fixture
def spy_temp(tmp_path, monkeypatch):
    """The system temporary folder, replaced by one the test can look into."""
    folder = tmp_path / "systemp"
    folder.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(folder))
    return folder


def _left(out_folder, spy):
    return sorted(p.name for p in out_folder.iterdir()), sorted(p.name for p in spy.iterdir())


def test_a_successful_export_leaves_only_its_output(untrained, tmp_path, spy_temp, monkeypatch):
    out = tmp_path / "out" / "m.onnx"
    out.parent.mkdir()
    seen = []
    trace = onnx_export._trace
    monkeypatch.setattr(onnx_export, "_trace", lambda loaded, path: (seen.append(path),
                                                                    trace(loaded, path))[1])
    assert main(["export", "--model", str(untrained), "--out", str(out)]) == 0
    assert seen[0].parent.parent == out.parent  # the scratch was beside the output
    assert seen[0].parent.name.startswith(".m.onnx.export-")
    assert _left(out.parent, spy_temp) == (["m.onnx"], [])


def test_a_failed_export_leaves_nothing(untrained, tmp_path, spy_temp, monkeypatch, capsys):
    out = tmp_path / "m.onnx"

    def broken(*args):
        raise onnx_export.UserError(f"{out}: cannot write the ONNX model: No space left")

    monkeypatch.setattr(onnx_export, "_finish", broken)
    assert main(["export", "--model", str(untrained), "--out", str(out)]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
    assert onnx_export.scratch_folders(out) == [] and not out.exists()
    assert [p.name for p in spy_temp.iterdir()] == []


def test_the_graph_for_diag_latency_needs_no_scratch(untrained, spy_temp):
    from diag.core.model_file import load_model

    assert onnx_export.onnx_graph_bytes(load_model(untrained))[:2]  # a graph, in memory
    assert [p.name for p in spy_temp.iterdir()] == []


@pytest.mark.slow
def test_a_killed_export_leaves_nothing_in_temp_and_the_next_export_clears_it(
        untrained, tmp_path, spy_temp):
    out = tmp_path / "m.onnx"
    env = {**os.environ, "TMPDIR": str(spy_temp)}
    # The trace is slowed down so the kill lands while the scratch folder exists.
    code = ("import time, sys; from diag.core import onnx_export as e; t = e._trace\n"
            "def slow(loaded, path):\n    t(loaded, path); time.sleep(60)\n"
            "e._trace = slow\nfrom diag.cli import main\n"
            f"sys.exit(main(['export', '--model', {str(untrained)!r}, '--out', {str(out)!r}]))\n")
    proc = subprocess.Popen([sys.executable, "-c", code], env=env)
    try:
        deadline = time.monotonic() + 120
        while not any(p.glob("fp32.onnx") for p in onnx_export.scratch_folders(out)):
            assert proc.poll() is None and time.monotonic() < deadline, "no scratch beside"
            time.sleep(0.05)
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    assert [p.name for p in spy_temp.iterdir()] == []  # nothing in the system temp folder
    assert len(onnx_export.scratch_folders(out)) == 1  # the kill's leftover, beside the output
    assert main(["export", "--model", str(untrained), "--out", str(out)]) == 0
    assert onnx_export.scratch_folders(out) == [] and out.exists()
    assert [p.name for p in spy_temp.iterdir()] == []


def test_a_running_exports_scratch_is_left_alone(untrained, tmp_path):
    out = tmp_path / "m.onnx"
    alive = tmp_path / f".m.onnx.export-{os.getppid()}-cafe.part"  # a process that runs
    dead = tmp_path / ".m.onnx.export-999999999-dead.part"
    alive.mkdir()
    dead.mkdir()
    assert main(["export", "--model", str(untrained), "--out", str(out)]) == 0
    assert alive.is_dir() and not dead.exists()
