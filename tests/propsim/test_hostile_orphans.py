"""Class 5: no orphans, no leftovers."""

import os
import signal
import subprocess
import sys
import time

import pytest

from propsim.cli import main
from tests.propsim.hostile import QUAD_B, airframe_with


def _children_of(pid: int) -> list[int]:
    out = subprocess.run(["ps", "-o", "pid=", "--ppid", str(pid)], capture_output=True, text=True)
    return [int(p) for p in out.stdout.split()]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    stat = open(f"/proc/{pid}/stat").read() if os.path.exists(f"/proc/{pid}/stat") else ""
    return " Z " not in stat  # a zombie is dead, only not yet reaped


@pytest.mark.slow
def test_kill_9_of_generate_leaves_no_worker(tmp_path):
    env = {**os.environ, "PROPDIAG_QUIET": "1"}
    proc = subprocess.Popen([sys.executable, "-m", "propsim.cli", "generate", str(QUAD_B),
                             "--out", str(tmp_path / "out"), "--clips-per-cell", "30",
                             "--workers", "2"], env=env)
    workers = []
    for _ in range(200):  # the pool starts after the airframe loads
        workers = _children_of(proc.pid)
        if len(workers) >= 2:
            break
        time.sleep(0.1)
    assert len(workers) >= 2, "the pool never started"
    time.sleep(1.0)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    deadline = time.time() + 5
    while time.time() < deadline and any(_alive(w) for w in workers):
        time.sleep(0.2)
    assert not [w for w in workers if _alive(w)]


def test_a_failed_generate_leaves_no_dataset_yaml(tmp_path, monkeypatch):
    import propsim.datasets.dataset as dataset

    def broken(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(dataset, "_make_clip", broken)
    out = tmp_path / "out"
    assert main(["generate", str(QUAD_B), "--out", str(out), "--clips-per-cell", "1",
                 "--duration", "0.2"]) == 2
    assert not out.exists()


@pytest.mark.slow
def test_stale_temporaries_and_staging_are_cleaned(tmp_path):
    from diag.recordings.importer import import_recordings

    out = tmp_path / "out"
    frame = airframe_with(tmp_path, "name: quad_b", "name: quad_b")
    assert main(["generate", str(frame), "--out", str(out), "--clips-per-cell", "1",
                 "--duration", "0.2"]) == 0
    stale = out / "clips" / ".quad_b_healthy_low_0000.wav.dead.part"
    stale.write_bytes(b"half")
    assert main(["generate", str(frame), "--out", str(out), "--clips-per-cell", "1",
                 "--duration", "0.2"]) == 0
    assert not stale.exists()
    staging = tmp_path / ".imported.x1.part"
    staging.mkdir()
    import_recordings([str(out / "clips")], tmp_path / "imported",
                      __import__("diag.recordings.importer").recordings.importer.Settings(
                          clip_seconds=0.15, label="healthy"))
    assert not staging.exists()


# A stand-in for a library's service (a local Ray): a child that starts its own child, then
# outlives its parent as Ray's agents outlive a killed driver. None of it runs our code.
SERVICE = ("import subprocess, sys, time; "
           "subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(60)']); "
           "time.sleep(60)")
DRIVER = ("import subprocess, sys, time; from propsim.io.processes import TreeReaper; "
          "reaper = TreeReaper(); subprocess.Popen([sys.executable, '-c', {service!r}]); "
          "time.sleep(1.5); {then}; print('ready', flush=True); time.sleep(60)")


def _driver_and_its_tree(then: str):
    from propsim.io.processes import descendants

    code = DRIVER.format(service=SERVICE, then=then)
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "ready"
    tree = [p for p in descendants(proc.pid) if "reap_tree" not in _cmdline(p)]
    assert len(tree) == 2, tree  # the service and its own child
    return proc, tree


def _cmdline(pid: int) -> str:
    try:
        return open(f"/proc/{pid}/cmdline", "rb").read().decode(errors="replace")
    except OSError:
        return ""


def _gone_within(pids, seconds: float) -> bool:
    deadline = time.time() + seconds
    while time.time() < deadline and any(_alive(p) for p in pids):
        time.sleep(0.1)
    return not any(_alive(p) for p in pids)


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="the reaper reads /proc")
def test_kill_9_of_a_driver_takes_a_library_s_processes_with_it():
    proc, tree = _driver_and_its_tree("pass")
    proc.kill()
    proc.wait()
    assert _gone_within(tree, 3.0), [p for p in tree if _alive(p)]


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="the reaper reads /proc")
def test_a_stopped_reaper_leaves_the_processes_alone():
    proc, tree = _driver_and_its_tree("reaper.stop()")
    try:
        proc.kill()
        proc.wait()
        time.sleep(1.0)  # more than the reaper's watch period
        assert all(_alive(p) for p in tree)
    finally:
        for p in tree:
            os.kill(p, signal.SIGKILL)


@pytest.mark.slow
def test_kill_9_of_a_ray_generate_leaves_no_ray_process(tmp_path):
    pytest.importorskip("ray")
    from propsim.io.processes import descendants

    env = {**os.environ, "PROPDIAG_QUIET": "1"}
    proc = subprocess.Popen([sys.executable, "-m", "propsim.cli", "generate", str(QUAD_B),
                             "--out", str(tmp_path / "out"), "--clips-per-cell", "30",
                             "--executor", "ray", "--workers", "1"], env=env)
    agents = {}
    for _ in range(600):  # Ray takes seconds to start
        agents = {p for p in descendants(proc.pid) if "Agent" in _cmdline(p)}
        if len(agents) >= 2:
            break
        time.sleep(0.1)
    assert agents, "the local Ray never started its agents"
    tree = [p for p in descendants(proc.pid) if "reap_tree" not in _cmdline(p)]
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert _gone_within(tree, 5.0), [_cmdline(p) for p in tree if _alive(p)]


FORKER = """
import os, time
print("ready", flush=True)
for _ in range(400):  # a raylet starting workers, as fast as it can
    if os.fork() == 0:
        time.sleep(60)
        os._exit(0)
    time.sleep(0.002)
time.sleep(60)
"""


def _in_session(session: int) -> list[int]:
    """Live (not zombie) processes of one session (field 6 of /proc/PID/stat)."""
    found = []
    for entry in filter(str.isdigit, os.listdir("/proc")):
        try:
            with open(f"/proc/{entry}/stat") as stat:
                fields = stat.read().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue
        if int(fields[3]) == session and fields[0] != "Z":
            found.append(int(entry))
    return found


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="the reaper reads /proc")
def test_the_reaper_leaves_nothing_of_a_process_that_forks_while_it_is_killed():
    from propsim.io.processes import _freeze_then_kill, descendants

    proc = subprocess.Popen([sys.executable, "-c", FORKER], stdout=subprocess.PIPE, text=True,
                            start_new_session=True)  # its own session: every child is in it
    try:
        assert proc.stdout.readline().strip() == "ready"
        time.sleep(0.1)  # forking now
        _freeze_then_kill({proc.pid: descendants(os.getpid())[proc.pid]}, os.getpid())
        deadline = time.time() + 3.0
        while _in_session(proc.pid) and time.time() < deadline:
            time.sleep(0.05)
        assert _in_session(proc.pid) == []
    finally:
        proc.kill()
        proc.wait()
        for pid in _in_session(proc.pid):
            os.kill(pid, signal.SIGKILL)


# A service whose child leaves home: started, it forks a grandchild and exits at once, so the
# grandchild is an orphan (reparented away from us) before the driver dies.
ORPHANING = ("import os, sys, time\n"
             "if os.fork() == 0:\n"
             "    print(os.getpid(), flush=True)\n"
             "    os.close(1)\n"  # so that the driver's run() sees the end of its output
             "    time.sleep(60)\n"
             "    os._exit(0)\n"
             "os._exit(0)\n")
ORPHAN_DRIVER = ("import subprocess, sys, time; from propsim.io.processes import TreeReaper; "
                 "reaper = TreeReaper(); "
                 "out = subprocess.run([sys.executable, '-c', {service!r}], stdout=subprocess.PIPE,"
                 " text=True).stdout; print(out.strip(), flush=True); time.sleep(60)")


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="the reaper reads /proc")
def test_kill_9_of_a_driver_takes_even_an_orphan_of_its_tree_with_it():
    from propsim.io.processes import descendants

    code = ORPHAN_DRIVER.format(service=ORPHANING)
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    orphan = int(proc.stdout.readline())
    try:
        assert _alive(orphan) and orphan not in descendants(proc.pid)  # no longer ours
        proc.kill()
        proc.wait()
        assert _gone_within([orphan], 3.0)
    finally:
        if _alive(orphan):
            os.kill(orphan, signal.SIGKILL)
