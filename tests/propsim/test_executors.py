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


def _server(reply: bytes | None):
    """A local port that accepts connections and answers each with ``reply`` (None: says
    nothing), as another service or a proxy would; returns its address."""
    import threading

    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(8)

    def serve():
        while True:
            conn, _ = srv.accept()
            conn.recv(64)
            if reply is not None:
                conn.sendall(reply)
                conn.close()

    threading.Thread(target=serve, daemon=True).start()
    return f"127.0.0.1:{srv.getsockname()[1]}"


@pytest.mark.parametrize("reply, says", [
    (None, "timed out"),  # accepts, answers nothing: Ray would retry for minutes
    (b"HTTP/1.1 400 Bad Request\r\n\r\n", "does not speak Ray's protocol"),
    (b"", "does not speak Ray's protocol"),  # closes at once
])
def test_an_address_that_is_no_ray_head_is_one_line_naming_it(reply, says, tmp_path, capsys,
                                                               monkeypatch):
    pytest.importorskip("ray")
    from propsim.datasets import executors

    def no_ray(*args, **kwargs):
        raise AssertionError("Ray was asked to connect; its own lines would follow")

    monkeypatch.setattr(executors, "REACH_TIMEOUT_S", 0.5)
    monkeypatch.setattr(sys.modules["ray"], "init", no_ray)
    address, out = _server(reply), tmp_path / "d"
    _one_line(capsys, ["generate", "quad_b", "--out", str(out), "--executor", "ray",
                       "--address", address], f"--address {address}: no Ray head answers there",
              out)
    with pytest.raises(executors.UserError, match=says):
        executors.check_reachable(address)


def test_a_grpc_server_s_answer_is_taken_for_a_ray_head():
    from propsim.datasets.executors import check_reachable

    settings = b"\x00\x00\x00\x04\x00\x00\x00\x00\x00"  # an empty HTTP/2 SETTINGS frame
    check_reachable(_server(settings))  # no refusal
