"""propsim speed: wavetable synthesis against a naive per-harmonic np.sin sum, and dataset
generation.

    python bench/bench_propsim.py

Prints, in one run: the real-time factor of rendering a 6 s, 16 kHz quadrotor clip (quad_a in
free field, and in a ShoeBox room with RT60 0.3 s) beside the naive reference rendering the
same recipe, the two renders' agreement, and the wall time and peak memory of generating the
paper-sized quad_a set (165 clips: 27 healthy, 14 prop_a and 14 prop_b per thrust level,
2 workers).
Targets: >= 300x real time free field, >= 50x in the room (one core), set in < 10 s, < 500 MB.
"""

from __future__ import annotations

import os
import resource
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")  # one core for the render timings

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from propsim.datasets.airframe import load_airframe, parse_airframe  # noqa: E402
from propsim.datasets.dataset import generate  # noqa: E402
from propsim.datasets.recipe import sample_recipe  # noqa: E402
from propsim.io.schema import load_yaml_file  # noqa: E402
from propsim.physics import synth  # noqa: E402

QUAD_A = ROOT / "propsim" / "configs" / "airframes" / "quad_a.yaml"
DURATION = 6.0


class NaiveLookup(synth.RevolutionLookup):
    """The reference: every harmonic of the revolution table summed with its own np.sin."""

    def __init__(self, turns):
        super().__init__(turns)
        self.turns = turns

    def read(self, table):
        coefficients = np.fft.rfft(table[:-1]) / (synth.TABLE_SIZE / 2)
        out = np.full(len(self.turns), coefficients[0].real / 2)  # the table's mean
        for k in np.flatnonzero(np.abs(coefficients[1:]) > 1e-9 * np.abs(coefficients).max()) + 1:
            c = coefficients[k]
            out += np.abs(c) * np.sin(2 * np.pi * k * self.turns + np.angle(c) + np.pi / 2)
        return out.astype(np.float32)


def best_time(fn, repeats=5):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - start)
    return min(times), result


def render_both(recipe):
    fast_s, fast = best_time(lambda: synth.render(recipe))
    synth.RevolutionLookup, original = NaiveLookup, synth.RevolutionLookup
    try:
        naive_s, naive = best_time(lambda: synth.render(recipe), repeats=2)
    finally:
        synth.RevolutionLookup = original
    error = np.max(np.abs(fast - naive)) / np.max(np.abs(naive))
    return fast_s, naive_s, error


def room_quad_a():
    data = load_yaml_file(QUAD_A)
    data["environment"] = {"kind": "room", "altitude_m": [1.2, 1.8], "room_min_m": [6.0, 5.0, 3.0],
                           "room_max_m": [6.0, 5.0, 3.0], "rt60_s": [0.3, 0.3]}
    return parse_airframe(data, "quad_a in a room")


def peak_rss_mb():
    kb = max(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
             resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)
    return kb / 1024


def main():
    free = sample_recipe(load_airframe(QUAD_A), "prop_a", "medium", 1, DURATION)
    room = sample_recipe(room_quad_a(), "prop_a", "medium", 1, DURATION)
    print(f"rendering a {DURATION:.0f} s, 16 kHz quadrotor clip "
          "(real-time factor, higher is faster)")
    print(f"{'case':<22}{'wavetable':>12}{'naive sin':>12}"
          f"{'speed-up':>10}{'max diff':>10}{'target':>9}")
    for name, recipe, target in (("free field", free, 300), ("room, RT60 0.3 s", room, 50)):
        fast_s, naive_s, error = render_both(recipe)
        print(f"{name:<22}{DURATION / fast_s:>11.0f}x{DURATION / naive_s:>11.0f}x"
              f"{naive_s / fast_s:>9.1f}x{error:>10.1e}{target:>8}x")

    counts = {"healthy": 27, "prop_a": 14, "prop_b": 14}
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        generate(load_airframe(QUAD_A), Path(tmp) / "paper", counts, DURATION, seed=0, workers=2,
                 progress=False)
        wall = time.perf_counter() - start
    total = 3 * sum(counts.values())
    print(f"\npaper-sized quad_a set: {total} clips of {DURATION:.0f} s, 2 workers: "
          f"{wall:.1f} s (target < 10 s), peak resident {peak_rss_mb():.0f} MB (target < 500 MB)")


if __name__ == "__main__":
    main()
