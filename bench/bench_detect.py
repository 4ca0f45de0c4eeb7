"""Streaming detector speed against real time on one core, and PropFault-v0 reset + step cost.

    python bench/bench_detect.py [--flights N]

One 0.1 s hop of a rendered quad_b flight through ``StreamingDetector.update``: the new STFT
frames, the window's normalisation and one forward pass, paper_cnn beside propnet (untrained
weights; the cost does not depend on them), and propnet judging every 2nd and 3rd hop.
Target: at least 100x real time, i.e. one hop (0.1 s of audio) in at most 1 ms.
``torch.set_num_threads(1)``. Not a test: it prints, it asserts nothing.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from diag.core.features import FeatureSettings  # noqa: E402
from diag.core.model_file import LoadedModel  # noqa: E402
from diag.core.models import build_model  # noqa: E402
from diag.online.detect import StreamingDetector  # noqa: E402
from diag.online.env import PropFaultEnv  # noqa: E402

torch.set_num_threads(1)
TARGET_X = 100.0


def loaded(name: str, settings: FeatureSettings) -> LoadedModel:
    kwargs = {"n_freq": settings.n_bins}
    if name == "paper_cnn":
        kwargs["n_frames"] = settings.frames_for_seconds(1.0)
    torch.manual_seed(0)  # the same untrained weights every run (the cost does not depend on them)
    model = build_model(name, **kwargs).eval()
    return LoadedModel(model, name, settings, ["healthy", "faulty"], {"window_s": 1.0})


def hop_ms(detector: StreamingDetector, flights: list, hop: int) -> float:
    """Median over flights of the mean cost of one hop once the window is full, in ms."""
    costs = []
    for samples in flights:
        detector.reset()
        start = detector.window_samples + hop  # warm: the window is full from here on
        for end in range(hop, start, hop):
            detector.update(samples[end - hop:end])
        t, n = time.perf_counter(), 0
        for end in range(start, len(samples) + 1, hop):
            detector.update(samples[end - hop:end])
            n += 1
        costs.append((time.perf_counter() - t) / n)
    return 1e3 * float(np.median(costs))


def env_costs(env: PropFaultEnv, seeds) -> tuple[float, float]:
    resets, steps = [], []
    for seed in seeds:
        t = time.perf_counter()
        env.reset(seed=seed)
        resets.append(time.perf_counter() - t)
        t, n, done = time.perf_counter(), 0, False
        while not done:
            done = env.step(0)[2]
            n += 1
        steps.append((time.perf_counter() - t) / n)
    return 1e3 * float(np.median(resets)), 1e3 * float(np.median(steps))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--flights", type=int, default=3, help="30 s quad_b flights (default 3)")
    args = parser.parse_args()

    env = PropFaultEnv(airframes=("quad_b",))
    reset_ms, step_ms = env_costs(env, range(args.flights))
    flights = []
    for seed in range(args.flights):
        env.reset(seed=seed)
        flights.append(env.unwrapped.flight.samples.copy())
    hop_s = env.hop_s
    print(f"PropFaultEnv (quad_b, 30 s): reset {reset_ms:.0f} ms (renders the flight, "
          f"{env.settings.flight_s / (reset_ms / 1e3):.0f}x real time), step {step_ms:.4f} ms")
    print(f"streaming detector, one {hop_s:g} s hop ({env.hop_samples} samples), one core; "
          f"target >= {TARGET_X:.0f}x real time = <= {1e3 * hop_s / TARGET_X:.1f} ms per hop")
    settings = FeatureSettings()
    for name, every in (("paper_cnn", 1), ("propnet", 1), ("propnet", 2), ("propnet", 3)):
        detector = StreamingDetector(loaded(name, settings), every_n_hops=every)
        ms = hop_ms(detector, flights, env.hop_samples)
        x = 1e3 * hop_s / ms
        label = f"{name}" + (f", model every {every} hops" if every > 1 else "")
        print(f"  {label:<32} {ms:6.3f} ms per hop  {x:6.0f}x real time  "
              f"{'ok' if x >= TARGET_X else 'below target'}")
    frames_only = StreamingDetector(loaded("propnet", settings))
    t = time.perf_counter()
    samples = flights[0]
    for end in range(env.hop_samples, len(samples) + 1, env.hop_samples):
        frames_only.ring.push(samples[end - env.hop_samples:end])
        if frames_only.ring.full:
            frames_only.ring.spectrogram()
    ms = 1e3 * (time.perf_counter() - t) / (len(samples) // env.hop_samples)
    print(f"  {'features alone (frames + window)':<32} {ms:6.3f} ms per hop")


if __name__ == "__main__":
    main()
