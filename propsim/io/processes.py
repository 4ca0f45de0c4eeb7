"""Worker processes that die with their parent.

A pool worker blocked on its task queue never notices that the parent was killed (kill -9
runs no clean-up), so each worker asks the kernel for SIGKILL when its parent dies (Linux
``prctl``), and a watchdog thread checks the parent as well where ``prctl`` is missing.
Processes a library starts, which run none of our code (a local Ray), are killed by a
watchdog process instead (``TreeReaper``).
"""

from __future__ import annotations

import ctypes
import os
import signal
import threading
import time
import uuid

_PR_SET_PDEATHSIG = 1
REAPER_MARK = "PROPSIM_REAPER_MARK"  # environment variable: which watchdog's tree a process is of
WATCH_EVERY_S = 0.5


def die_with_parent(parent_pid: int) -> None:
    """Pool initializer: end this worker as soon as ``parent_pid`` is gone."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    except (OSError, AttributeError):
        pass  # not Linux: the watchdog alone does it
    if os.getppid() != parent_pid:  # the parent died before prctl took effect
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True).start()


def _watch_parent(parent_pid: int) -> None:
    while os.getppid() == parent_pid:
        time.sleep(WATCH_EVERY_S)
    os._exit(1)


class TreeReaper:
    """A watchdog process that kills this process's descendants when this process is killed.

    ``die_with_parent`` needs code in each child; a service started by a library (a local Ray:
    its GCS, raylet, dashboard and runtime-env agents) runs none of ours. Its agents notice a
    dead raylet and then wait about a minute on a GCS that is gone, so a ``kill -9`` of the
    driver left them running. The watchdog, a child of ours that holds the read end of a pipe,
    keeps a list of our descendants (Linux ``/proc``) every ``WATCH_EVERY_S``; when the pipe
    closes without ``stop()`` (we died: the kernel closes it for us) it stops them all, every
    process that carries our mark in its environment (an orphan of our tree, whose parent
    exited, is no one's descendant) and whatever they started meanwhile, then kills them
    (``_freeze_then_kill``). Our
    end of the pipe is not inherited by other children, so only our own death closes it.
    Where ``/proc`` is missing it does nothing."""

    def __init__(self):
        import subprocess
        import sys

        self._process = None
        if not os.path.isdir("/proc/self"):
            return
        # Every process started from here on inherits this mark, even one whose parent exits
        # before us (an orphan is no longer our descendant): the watchdog finds it by it.
        self._mark = f"{os.getpid()}-{uuid.uuid4().hex}"
        os.environ[REAPER_MARK] = self._mark
        code = (f"from propsim.io.processes import reap_tree; "
                f"reap_tree({os.getpid()}, {self._mark!r})")
        self._process = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE,
                                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                         start_new_session=True)  # not killed with our group

    def stop(self) -> None:
        """We end normally: the watchdog leaves our (already stopped) descendants alone."""
        if self._process is None:
            return
        if os.environ.get(REAPER_MARK) == self._mark:
            del os.environ[REAPER_MARK]
        try:
            self._process.stdin.write(b"stop\n")
            self._process.stdin.close()
        except OSError:
            pass
        self._process.wait(timeout=10)
        self._process = None


def reap_tree(parent_pid: int, mark: str | None = None) -> None:
    """The watchdog of ``TreeReaper``: runs in its own process until the pipe on stdin closes;
    then every descendant it knew, and every process carrying ``mark`` in its environment, goes."""
    import select

    me, tree = os.getpid(), {}
    while True:
        ready, _, _ = select.select([0], [], [], WATCH_EVERY_S)
        if ready:
            data = os.read(0, 64)
            if b"stop" in data:
                return
            if not data:  # the parent is gone: its end of the pipe closed
                break
        tree = {**{p: s for p, s in tree.items() if _start_time(p) == s},
                **descendants(parent_pid, exclude=me)}
    _freeze_then_kill({**tree, **(_marked(mark, exclude=me) if mark else {})}, me)


def _marked(mark: str, exclude: int) -> dict[int, int]:
    """Every process whose environment holds ``REAPER_MARK=mark``, as {pid: start time}."""
    needle, found = f"{REAPER_MARK}={mark}".encode(), {}
    for entry in filter(str.isdigit, os.listdir("/proc")):
        pid = int(entry)
        try:
            with open(f"/proc/{pid}/environ", "rb") as handle:
                carries = needle in handle.read().split(b"\0")
        except OSError:
            continue
        start = _start_time(pid) if carries and pid != exclude else None
        if start is not None:
            found[pid] = start
    return found


def _freeze_then_kill(tree: dict, me: int) -> None:
    """SIGSTOP every process of ``tree`` ({pid: start time}) and every descendant of them,
    round after round until a round finds none new, then SIGKILL them all. Killed at once, a
    process could fork in the moment between the listing and its kill (a raylet starting a
    worker), and the child would outlive it; a stopped process forks nothing."""
    known, frozen = dict(tree), set()
    while True:
        ours = {p for p, start in known.items() if _start_time(p) == start}  # not a reused pid
        known.update({p: s for p, s in _descendants_of(ours, exclude=me).items()
                      if p not in known})
        pending = [p for p in known if p not in frozen]
        if not pending:
            break
        for pid in pending:
            _signal(pid, known[pid], signal.SIGSTOP)
            frozen.add(pid)
    for pid in frozen:
        _signal(pid, known[pid], signal.SIGKILL)


def _signal(pid: int, start_time: int, signum: int) -> None:
    """Signal ``pid`` unless that number is another process's now (another start time)."""
    if _start_time(pid) != start_time:
        return
    try:
        os.kill(pid, signum)
    except OSError:
        pass


def descendants(pid: int, exclude: int | None = None) -> dict[int, int]:
    """Every process below ``pid`` now, as {pid: start time} (Linux ``/proc``)."""
    return _descendants_of({pid}, exclude)


def _descendants_of(roots: set, exclude: int | None) -> dict[int, int]:
    children: dict[int, list] = {}
    starts = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        stat = _stat(int(entry))
        if stat is not None:
            children.setdefault(stat[0], []).append(int(entry))
            starts[int(entry)] = stat[1]
    found, todo = {}, list(roots)
    while todo:
        for child in children.get(todo.pop(), []):
            if child != exclude and child not in found:
                found[child] = starts[child]
                todo.append(child)
    return found


def _stat(pid: int) -> tuple[int, int] | None:
    """(parent pid, start time) of a process, None when it is gone."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as handle:
            fields = handle.read().rsplit(b")", 1)[1].split()
    except (OSError, IndexError):
        return None
    return int(fields[1]), int(fields[19])  # ppid, starttime (fields 4 and 22 of stat)


def _start_time(pid: int) -> int | None:
    stat = _stat(pid)
    return None if stat is None else stat[1]
