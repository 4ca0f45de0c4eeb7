"""Where ``propsim generate`` renders: this machine's processes (``dataset.generate`` itself)
or Ray tasks, on a local Ray started for the run or on a running cluster.

On Ray each task renders one clip and returns its samples and manifest row to the driver,
which writes them with the same atomic writes as the local path. So no shared filesystem is
needed (workers need only propdiag installed), the driver is the only writer (the resume rule,
"a clip is done when its row file exists", holds unchanged), and the bytes are those of the
local executor. The cost is moving each clip through Ray's object store: 384 KB for 6 s at
16 kHz, small beside the time it takes to render.
"""

from __future__ import annotations

import socket
from collections.abc import Callable
from pathlib import Path

from propsim.datasets.airframe import Airframe
from propsim.datasets.dataset import rendered_job, write_clip
from propsim.io.errors import UserError
from propsim.io.processes import TreeReaper

INSTALL_HINT = ("--executor ray needs Ray, which is not installed: pip install \"propdiag[ray]\" "
                "(from a checkout: pip install -e \".[ray]\")")
REACH_TIMEOUT_S = 5.0  # Ray itself retries an unreachable head for minutes
# A Ray head's GCS is a gRPC server: it answers HTTP/2's connection preface with a SETTINGS
# frame at once. An address that accepts connections but is no Ray head (another service, a
# proxy) would make Ray retry for minutes, printing its own lines (or its token message).
HTTP2_PREFACE = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n" + b"\x00\x00\x00\x04\x00\x00\x00\x00\x00"
SETTINGS_FRAME = 0x04
IN_FLIGHT_PER_CPU = 2  # queued tasks per CPU: every worker busy, memory bounded at any size


def _ray():
    try:
        import ray
    except ImportError:
        raise UserError(INSTALL_HINT) from None
    return ray


class RayExecutor:
    """Renders clips as Ray tasks. ``address``: a running cluster (``ray start --head`` prints
    it; "auto" finds one on this node); None starts a local Ray with ``workers`` CPUs, which
    stops when the run ends. Use it as a context manager to connect before anything is
    written (an unreachable address then leaves no folder behind); ``render`` connects by itself
    otherwise."""

    def __init__(self, address: str | None = None, workers: int = 1):
        if address is None and workers < 1:
            raise UserError(f"workers: must be at least 1, got {workers}")
        self.address, self.workers = address, workers
        self._ray = _ray()
        self._connected_here = False
        self._reaper = None

    def __enter__(self) -> RayExecutor:
        self._connect()
        return self

    def __exit__(self, *exc) -> bool:
        self._disconnect()
        return False

    def render(self, todo: list[tuple[Airframe, dict]], clips: Path,
               clip_done: Callable[[], object], noise=None) -> None:
        """Render each (airframe, job) of ``todo``, writing each clip into ``clips`` as it
        comes back; ``noise`` is the run's noise mix (a recipe step), or None."""
        if not todo:
            return
        ray = self._ray
        own = not ray.is_initialized()
        if own:
            self._connect()
        try:
            task = ray.remote(num_cpus=1)(rendered_job)
            shared = {id(f): ray.put(f) for f, _ in todo}  # each airframe shipped once
            limit = IN_FLIGHT_PER_CPU * max(1, int(ray.cluster_resources().get("CPU", 1)))
            waiting, pending = list(todo), {}
            while waiting or pending:
                while waiting and len(pending) < limit:
                    frame, job = waiting.pop(0)
                    pending[task.remote(shared[id(frame)], job, noise)] = (frame, job)
                ready, _ = ray.wait(list(pending), num_returns=1)
                frame, job = pending.pop(ready[0])
                samples, row = ray.get(ready[0])
                write_clip(clips, job, samples, row, frame.sample_rate)
                clip_done()
        finally:
            if own:
                self._disconnect()

    def _connect(self) -> None:
        ray = self._ray
        options = dict(include_dashboard=False, log_to_driver=False, configure_logging=False)
        try:
            if self.address is None:
                # A local Ray's agents outlive a killed driver by a minute; the reaper kills
                # them with it. No dashboard: nothing is served for a run that ends with it.
                self._reaper = TreeReaper()
                ray.init(num_cpus=self.workers, **options)
            else:
                check_reachable(self.address)
                ray.init(address=self.address, **options)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            self._stop_reaper()
            where = self.address or "a local Ray"
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise UserError(f"--address {where}: cannot connect to Ray: {first}") from None
        self._connected_here = True

    def _disconnect(self) -> None:
        if self._connected_here:  # a local Ray stops here; a cluster is only left
            self._ray.shutdown()
            self._connected_here = False
        self._stop_reaper()

    def _stop_reaper(self) -> None:
        if self._reaper is not None:
            self._reaper.stop()
            self._reaper = None


def check_reachable(address: str) -> None:
    """A HOST:PORT that accepts a connection within a few seconds ("auto": Ray looks itself)."""
    if address == "auto":
        return
    host, colon, port = address.split("://", 1)[-1].rpartition(":")
    if not colon or not host or not port.isdigit():
        raise UserError(f"--address {address}: expected HOST:PORT of a Ray head "
                        "(ray start --head prints it) or auto")
    try:
        with socket.create_connection((host, int(port)), timeout=REACH_TIMEOUT_S) as conn:
            conn.sendall(HTTP2_PREFACE)
            answer = _read_at_least(conn, 9)  # a frame header: length 3, type 1, flags 1, id 4
    except OSError as exc:
        raise UserError(f"--address {address}: no Ray head answers there "
                        f"({exc.strerror or exc}); start one with ray start --head") from None
    if len(answer) < 9 or answer[3] != SETTINGS_FRAME:
        raise UserError(f"--address {address}: no Ray head answers there (something accepts "
                        f"connections but does not speak Ray's protocol); give the HOST:PORT "
                        f"that ray start --head prints")


def _read_at_least(conn: socket.socket, size: int) -> bytes:
    """Up to ``size`` bytes, fewer when the peer closes (a timeout raises OSError)."""
    data = b""
    while len(data) < size:
        chunk = conn.recv(size - len(data))
        if not chunk:
            break
        data += chunk
    return data


def make_executor(name: str, address: str | None, workers: int):
    """The ``--executor`` choice: None for local processes, or a RayExecutor."""
    if name == "local":
        if address is not None:
            raise UserError("--address is only used with --executor ray")
        return None
    if name == "ray":
        return RayExecutor(address, workers)
    raise UserError(f"--executor: unknown executor {name!r}; use local or ray")
