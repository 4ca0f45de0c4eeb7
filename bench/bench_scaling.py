"""propsim generate on the local executor and on Ray at 1 and 2 workers, on this machine.

    python bench/bench_scaling.py [--clips-per-cell N] [--duration S]

The same quad_b dataset (default 5 clips per cell: 45 clips of 6 s) is rendered into a fresh
folder each time; the output must be byte-identical to the local executor's. Printed: render
wall time, clips per second, Ray's start-up (once per run or cluster, left out of the rate) and
the overhead per task, (Ray's time - local's time at the same worker count) / clips * workers:
the extra busy time each task costs a worker. Not a test: it prints, it asserts nothing.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("PROPDIAG_QUIET", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from propsim.datasets.airframe import load_airframe  # noqa: E402
from propsim.datasets.dataset import generate  # noqa: E402
from propsim.datasets.executors import RayExecutor  # noqa: E402


def contents(folder: Path) -> dict:
    return {p.relative_to(folder): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file()}


def timed_local(frame, root: Path, args, workers: int) -> tuple[float, float, Path]:
    t = time.perf_counter()
    out = generate(frame, root / f"local{workers}", args.clips_per_cell, args.duration, 0,
                   workers, progress=False)
    return 0.0, time.perf_counter() - t, out


def timed_ray(frame, root: Path, args, workers: int) -> tuple[float, float, Path]:
    t = time.perf_counter()
    with RayExecutor(workers=workers) as executor:
        started = time.perf_counter() - t
        t = time.perf_counter()
        out = generate(frame, root / f"ray{workers}", args.clips_per_cell, args.duration, 0,
                       progress=False, executor=executor)
        return started, time.perf_counter() - t, out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clips-per-cell", type=int, default=5)
    parser.add_argument("--duration", type=float, default=6.0)
    args = parser.parse_args()
    frame = load_airframe("quad_b")
    n = 9 * args.clips_per_cell
    print(f"quad_b, {n} clips of {args.duration:g} s; {os.cpu_count()} cores, load "
          f"{os.getloadavg()[0]:.2f} at the start")
    print(f"{'executor':<10}{'workers':>8}{'start s':>9}{'render s':>10}{'clips/s':>9}"
          f"{'vs local':>10}{'overhead/task ms':>18}{'same bytes':>12}")
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        local = {}
        for workers in (1, 2):
            for name, run in (("local", timed_local), ("ray", timed_ray)):
                started, wall, out = run(frame, root, args, workers)
                if name == "local":
                    local[workers] = (wall, contents(out))
                base_wall, base_bytes = local[workers]
                overhead = (wall - base_wall) / n * workers * 1e3
                print(f"{name:<10}{workers:>8}{started:>9.1f}{wall:>10.2f}{n / wall:>9.2f}"
                      f"{base_wall / wall:>9.0%}{overhead:>18.1f}"
                      f"{'yes' if contents(out) == base_bytes else 'NO':>12}")


if __name__ == "__main__":
    main()
