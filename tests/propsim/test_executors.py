"""propsim generate on Ray: the local executor's bytes, its resume, progress per clip, and one
line (nothing written) when Ray is missing or its address answers nothing."""

import socket
import sys
from pathlib import Path

import pytest

from propsim.cli import main
from propsim.datasets.dataset import generate


def _files(folder: Path) -> dict:
    return {p.relative_to(folder): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file() and p.name != "dataset.yaml"}


def _one_line(capsys, argv, match, out: Path):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and match in err, err
    assert not out.exists()


def test_without_ray_the_flag_says_how_to_install_it(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray now fails
    out = tmp_path / "d"
    _one_line(capsys, ["generate", "quad_b", "--out", str(out), "--executor", "ray"],
              'pip install "propdiag[ray]"', out)


@pytest.mark.slow
def test_an_address_that_answers_nothing(tmp_path, capsys):
    pytest.importorskip("ray")
    with socket.socket() as probe:  # a port that was free a moment ago: nobody listens there
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    out = tmp_path / "d"
    _one_line(capsys, ["generate", "quad_b", "--out", str(out), "--executor", "ray",
                       "--address", f"127.0.0.1:{port}"], "no Ray head answers there", out)


def test_a_fleet_on_an_address_that_answers_nothing(tmp_path, capsys):
    pytest.importorskip("ray")
    out = tmp_path / "f"
    _one_line(capsys, ["generate", "fleet", "--airframes", "2", "--out", str(out), "--executor",
                       "ray", "--address", "127.0.0.1:1"], "no Ray head answers there", out)


def test_an_address_that_is_not_host_and_port(tmp_path, capsys):
    pytest.importorskip("ray")
    out = tmp_path / "d"
    _one_line(capsys, ["generate", "quad_b", "--out", str(out), "--executor", "ray",
                       "--address", "127.0.0.1:notaport"], "expected HOST:PORT", out)


def test_address_needs_the_ray_executor(tmp_path, capsys):
    out = tmp_path / "d"
    _one_line(capsys, ["generate", "quad_b", "--out", str(out), "--address", "h:6379"],
              "only used with --executor ray", out)


@pytest.mark.slow
def test_ray_writes_the_local_bytes_resumes_and_reports_each_clip(tmp_path, quad_a):
    pytest.importorskip("ray")
    from propsim.datasets.executors import RayExecutor

    local = generate(quad_a, tmp_path / "local", 1, 0.5, 7, workers=1, progress=False)
    expected = _files(local)
    with RayExecutor(workers=2) as ray_executor:
        on_ray = generate(quad_a, tmp_path / "ray", 1, 0.5, 7, progress=False,
                          executor=ray_executor)
        assert _files(on_ray) == expected
        # An interruption: three clips never finished, the manifest never written.
        for name in ("quad_a_healthy_low_0000", "quad_a_prop_a_high_0000",
                     "quad_a_prop_b_medium_0000"):
            (on_ray / "clips" / f"{name}.json").unlink()
        (on_ray / "manifest.csv").unlink()
        kept = (on_ray / "clips" / "quad_a_prop_b_low_0000.json").stat().st_mtime_ns
        finished = []
        todo = [{"id": "quad_a_healthy_low_0000", "condition": "healthy", "thrust": "low",
                 "seed": 1, "duration_s": 0.5}]
        ray_executor.render([(quad_a, job) for job in todo], tmp_path, lambda: finished.append(1))
        assert finished == [1] and (tmp_path / "quad_a_healthy_low_0000.json").exists()
        generate(quad_a, on_ray, 1, 0.5, 7, progress=False, executor=ray_executor)
    assert _files(on_ray) == expected
    assert (on_ray / "clips" / "quad_a_prop_b_low_0000.json").stat().st_mtime_ns == kept
