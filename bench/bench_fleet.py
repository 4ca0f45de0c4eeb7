"""Fleet generation speed: clips per second and real-time factor on 1 and 2 workers, side by side.

    python bench/bench_fleet.py [AIRFRAMES] [DURATION_S] [--noise BANK]
    python bench/bench_fleet.py [AIRFRAMES] [DURATION_S] [--noise BANK] --against TREE [--repeat R]

Generates AIRFRAMES members (default 6) of the built-in fleet family, 2 healthy clips per thrust
level each and about as many faulty, DURATION_S seconds (default 1), into a fresh temporary
folder per worker count. With --noise, every clip is mixed with that noise bank too
(propsim/datasets/noise_bank.py). Target: >= 150x real time on 2 workers.

--against TREE: the same generation in a fresh process whose propdiag is TREE's (another
checkout, e.g. ``git worktree add --detach ../base HEAD~3``), then this tree's, in turn,
``--repeat`` times (best run counts), on 1 and 2 workers; it prints both trees' real-time
factors and their ratio side by side, and how far this tree's clips are from TREE's (the same
seeds, so any difference is the renderer's). Not a test: it prints.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import soundfile as sf

ROOT = Path(__file__).resolve().parents[1]
# The propdiag measured: this tree's, or TREE's in the runs that --against starts.
sys.path.insert(0, os.environ.get("BENCH_TREE", str(ROOT)))

from trees import commit, tree_env  # noqa: E402

from propsim.datasets.family import load_family  # noqa: E402
from propsim.datasets.fleet import generate_fleet  # noqa: E402
from propsim.datasets.noise_bank import NoiseMix, load_noise_bank  # noqa: E402

WORKERS = (1, 2)


def timed(airframes: int, duration_s: float, workers: int, noise, out: Path) -> dict:
    started = time.perf_counter()
    generate_fleet(load_family("fleet"), out, airframes, 2, duration_s, seed=0,
                   workers=workers, progress=False, noise=noise)
    wall = time.perf_counter() - started
    clips = sum(1 for _ in (out / "clips").glob("*.wav"))
    return {"clips": clips, "wall_s": round(wall, 2), "clips_per_s": round(clips / wall, 2),
            "real_time_factor": round(clips * duration_s / wall, 1)}


def in_tree(tree: Path, args, workers: int, out: Path) -> dict:
    """``timed`` in a fresh process whose propdiag is ``tree``'s."""
    argv = [sys.executable, str(Path(__file__).resolve()), str(args.airframes),
            str(args.duration_s), "--one", str(workers), "--out", str(out)]
    if args.noise:
        argv += ["--noise", args.noise]
    env = {**tree_env(tree), "BENCH_TREE": str(tree)}
    done = subprocess.run(argv, env=env, cwd=tree, check=True, capture_output=True, text=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def clip_difference(before: Path, after: Path) -> dict:
    """How far ``after``'s clips are from ``before``'s, clip by clip (same names)."""
    names = sorted(p.name for p in (before / "clips").glob("*.wav"))
    worst, same, ratios = 0.0, 0, []
    for name in names:
        a, _ = sf.read(before / "clips" / name, dtype="float64")
        b, _ = sf.read(after / "clips" / name, dtype="float64")
        worst = max(worst, float(np.max(np.abs(a - b))))
        same += bool(np.array_equal(a, b))
        ratios.append(np.sum((a - b) ** 2) / (np.sum(a * a) + 1e-30))
    return {"clips": len(names), "identical": same, "max_abs": worst,
            "worst_db": float(10 * np.log10(max(ratios) + 1e-30))}


def against(base: Path, args) -> None:
    trees = {"before": base.resolve(), "after": ROOT}
    loads, best = [os.getloadavg()[0]], {}
    with tempfile.TemporaryDirectory() as tmp:
        for attempt in range(args.repeat):
            for workers in WORKERS:
                for name, tree in trees.items():
                    out = Path(tmp) / f"{name}-{workers}-{attempt}"
                    run = in_tree(tree, args, workers, out)
                    if (name, workers) not in best or run["wall_s"] < best[name, workers]["wall_s"]:
                        best[name, workers] = run
                    loads.append(os.getloadavg()[0])
        difference = clip_difference(Path(tmp) / "before-2-0", Path(tmp) / "after-2-0")
    print(f"fleet generation, {args.airframes} airframes of {args.duration_s} s clips"
          f"{', noise ' + args.noise if args.noise else ''}; best of {args.repeat} run(s) each")
    print(f"  before = {base} ({commit(base)}); after = {ROOT} ({commit(ROOT)})")
    print(f"  {'workers':>8}{'clips':>7}{'before x rt':>13}{'after x rt':>12}{'ratio':>8}")
    for workers in WORKERS:
        b, a = best["before", workers], best["after", workers]
        print(f"  {workers:>8}{a['clips']:>7}{b['real_time_factor']:>13}"
              f"{a['real_time_factor']:>12}{b['wall_s'] / a['wall_s']:>7.2f}x")
    d = difference
    print(f"  clips: {d['identical']} of {d['clips']} identical to before; largest sample "
          f"difference {d['max_abs']:.2g} (full scale 1); worst clip's difference "
          f"{d['worst_db']:.1f} dB re the clip")
    print(f"  load average (1 min) during the runs: {min(loads):.2f} to {max(loads):.2f}, on "
          f"{os.cpu_count()} cores; target >= 150x real time on 2 workers")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("airframes", type=int, nargs="?", default=6)
    parser.add_argument("duration_s", type=float, nargs="?", default=1.0)
    parser.add_argument("--noise", default=None)
    parser.add_argument("--against", type=Path, metavar="TREE")
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument("--one", type=int, metavar="WORKERS", help=argparse.SUPPRESS)
    parser.add_argument("--out", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.against is not None:
        return against(args.against, args)
    noise = None if args.noise is None else NoiseMix(load_noise_bank(args.noise))
    if args.one is not None:  # one run for --against, in the tree's own process
        print(json.dumps(timed(args.airframes, args.duration_s, args.one, noise, args.out)))
        return
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for workers in WORKERS:
            results[workers] = timed(args.airframes, args.duration_s, workers, noise,
                                     Path(tmp) / f"fleet{workers}")
    print(f"{'workers':>8} {'clips':>6} {'wall s':>8} {'clips/s':>8} {'x real time':>12}")
    for workers, r in results.items():
        print(f"{workers:>8} {r['clips']:>6} {r['wall_s']:>8} {r['clips_per_s']:>8} "
              f"{r['real_time_factor']:>12}")
    print(f"2 workers / 1 worker: {results[1]['wall_s'] / results[2]['wall_s']:.2f}x; "
          f"target >= 150x real time on 2 workers")
    print(json.dumps({"airframes": args.airframes, "duration_s": args.duration_s,
                      "noise": args.noise, "results": results}))


if __name__ == "__main__":
    main()
