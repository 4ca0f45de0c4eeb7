"""PropFault-v0 speed: episode reset (draw + render a flight) and per-step cost, against real time.

    python bench/bench_env.py [--episodes N]

Default flight (30 s, 0.1 s hops, quad_a and quad_b). Reset renders the whole flight up front,
so it dominates; a step only slices one hop. Also times the spectrogram wrapper's step and one
rgb_array render of a full flight. One core.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")  # one core, like the detector bench

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import torch  # noqa: E402

from diag.online.env import PropFaultEnv  # noqa: E402
from diag.online.wrappers import SpectrogramObservation  # noqa: E402

torch.set_num_threads(1)


def time_episodes(env, episodes: int) -> tuple[list, list, list]:
    """Reset and per-step wall times (s) over full never-alarm episodes, and flight lengths."""
    resets, steps, flights = [], [], []
    for seed in range(episodes):
        t = time.perf_counter()
        env.reset(seed=seed)
        resets.append(time.perf_counter() - t)
        t, n, done = time.perf_counter(), 0, False
        while not done:
            _, _, terminated, truncated, _ = env.step(0)
            n, done = n + 1, terminated or truncated
        steps.append((time.perf_counter() - t) / n)
        flights.append(env.unwrapped.settings.flight_s)
    return resets, steps, flights


def report(name: str, resets, steps, flights, hop_s: float) -> None:
    reset_ms, step_ms = 1e3 * np.median(resets), 1e3 * np.median(steps)
    episode_s = np.median(resets) + np.median(steps) * np.median(flights) / hop_s
    print(f"{name:<24} reset {reset_ms:7.1f} ms   step {step_ms:7.4f} ms   "
          f"steps/s {1e3 / step_ms:10.0f} (real time {1 / hop_s:.0f})   "
          f"episode {np.median(flights) / episode_s:6.0f}x real time")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=10)
    args = parser.parse_args()

    env = PropFaultEnv()
    report("PropFaultEnv (raw hop)", *time_episodes(env, args.episodes), env.hop_s)
    wrapped = SpectrogramObservation(PropFaultEnv())
    report("+ SpectrogramObservation", *time_episodes(wrapped, args.episodes), env.hop_s)

    drawn = PropFaultEnv(render_mode="rgb_array")
    drawn.reset(seed=0)
    while not drawn.step(0)[2]:
        pass
    drawn.render()  # the first call also imports matplotlib's colour maps
    t = time.perf_counter()
    image = drawn.render()
    print(f"rgb_array render of a full {drawn.settings.flight_s:.0f} s flight: "
          f"{1e3 * (time.perf_counter() - t):.1f} ms, {image.shape} {image.dtype}")


if __name__ == "__main__":
    main()
