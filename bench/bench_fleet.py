"""Fleet generation speed: clips per second and real-time factor on 1 and 2 workers, side by side.

    python bench/bench_fleet.py [AIRFRAMES] [DURATION_S] [--noise BANK]

Generates AIRFRAMES members (default 6) of the built-in fleet family, 2 healthy clips per thrust
level each and about as many faulty, DURATION_S seconds (default 1), into a fresh temporary
folder per worker count. With --noise, every clip is mixed with that noise bank too
(propsim/noise_bank.py). Target: >= 150x real time on 2 workers.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from propsim.family import load_family  # noqa: E402
from propsim.fleet import generate_fleet  # noqa: E402
from propsim.noise_bank import NoiseMix, load_noise_bank  # noqa: E402


def timed(airframes: int, duration_s: float, workers: int, noise) -> tuple[int, float]:
    with tempfile.TemporaryDirectory() as tmp:
        started = time.perf_counter()
        out = generate_fleet(load_family("fleet"), Path(tmp) / "fleet", airframes, 2,
                             duration_s, seed=0, workers=workers, progress=False, noise=noise)
        wall = time.perf_counter() - started
        clips = sum(1 for _ in (out / "clips").glob("*.wav"))
    return clips, wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("airframes", type=int, nargs="?", default=6)
    parser.add_argument("duration_s", type=float, nargs="?", default=1.0)
    parser.add_argument("--noise", default=None)
    args = parser.parse_args()
    noise = None if args.noise is None else NoiseMix(load_noise_bank(args.noise))
    results = {}
    for workers in (1, 2):
        clips, wall = timed(args.airframes, args.duration_s, workers, noise)
        results[workers] = {"clips": clips, "wall_s": round(wall, 2),
                            "clips_per_s": round(clips / wall, 2),
                            "real_time_factor": round(clips * args.duration_s / wall, 1)}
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
