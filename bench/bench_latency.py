"""``diag latency``'s replay: flights per second before and after, side by side, same flights.

    python bench/bench_latency.py [--model MODEL.pt] [--flights N] [--workers W]

before: what ``diag latency`` did per flight until the fast replay (``env.reset`` renders the
flight, ``detect.hop_probabilities`` walks it hop by hop through the detector's ring and runs
the model in batches of 64, one process). after: ``replay.replay_flights`` (one STFT of the
whole flight, windows in batches of 32, W worker processes), first with an empty cache (every
flight rendered and judged), then with the rendered flights cached (what a first run with
another model finds), then with flights and P(faulty) cached (a rerun of the same model with
another rule, drift or target). "after" judges the windows with ONNX Runtime where it is
installed (``window_judge``); the first "after" row keeps torch, to show what that adds.
The 6 s baseline clips are judged in both. It also prints the largest per-hop difference in
P(faulty) between the two paths. Without --model an untrained propnet is used (the cost does
not depend on the weights). Not a test: it prints.
"""

from __future__ import annotations

import argparse
import multiprocessing
import sys
import tempfile
import time
from functools import partial
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from diag.core.features import FeatureSettings  # noqa: E402
from diag.core.model_file import save_model  # noqa: E402
from diag.core.models import build_model  # noqa: E402
from diag.online.detect import StreamingDetector, hop_probabilities  # noqa: E402
from diag.online.env import PropFaultEnv  # noqa: E402
from diag.online.latency import _baseline_alarm, _baseline_measure  # noqa: E402
from diag.online.replay import ReplayJob, default_workers, replay_flights  # noqa: E402


def before(model, seeds) -> tuple[float, list]:
    torch.set_num_threads(1)
    env, detector = PropFaultEnv(airframes=("quad_b",)), StreamingDetector(model)
    t, ps = time.perf_counter(), []
    for seed in seeds:
        env.reset(seed=seed)
        samples = np.clip(env.unwrapped.flight.samples, -1.0, 1.0).astype(np.float32)
        ps.append(hop_probabilities(detector, samples, env.hop_samples))
        _baseline_alarm(detector, samples, 6.0)
    return time.perf_counter() - t, ps


def after(model, seeds, workers, cache, runtime="auto") -> tuple[float, list]:
    env = PropFaultEnv(airframes=("quad_b",))
    job = ReplayJob(env.settings, env.hop_samples, model, None, 1, cache, runtime)
    t = time.perf_counter()
    records = replay_flights(job, seeds, (partial(_baseline_measure, 6.0),), workers)
    return time.perf_counter() - t, [r["p"] for r in records]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", help="model file (default: an untrained propnet)")
    parser.add_argument("--flights", type=int, default=12, help="30 s quad_b flights (12)")
    parser.add_argument("--workers", type=int, default=default_workers())
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        model = args.model
        if model is None:
            torch.manual_seed(0)
            model = save_model(Path(tmp) / "untrained.pt", build_model("propnet").eval(),
                               "propnet", FeatureSettings(), ["healthy", "faulty"])
        seeds = range(args.flights)
        slow, ps_before = before(model, seeds)
        torch_cold, _ = after(model, seeds, args.workers, None, "torch")
        cache = Path(tmp) / "cache"
        cold, ps_after = after(model, seeds, args.workers, str(cache))
        for judged in cache.glob("*.*.npy"):  # keep the renders, drop the probabilities
            judged.unlink()
        rendered, _ = after(model, seeds, args.workers, str(cache))
        warm, ps_warm = after(model, seeds, args.workers, str(cache))
    diff = max(float(np.nanmax(np.abs(a - b))) for a, b in zip(ps_before, ps_after))
    assert all(np.array_equal(a, b, equal_nan=True) for a, b in zip(ps_after, ps_warm))
    n = args.flights
    print(f"{n} quad_b flights of 30 s, 6 s baseline clips judged too; {args.workers} workers")
    print(f"  {'before (serial, hop by hop)':<34} {n / slow:6.2f} flights/s  1.0x")
    for label, s in (("after, empty cache, torch model", torch_cold),
                     ("after, empty cache", cold), ("after, flights cached", rendered),
                     ("after, flights + P(faulty) cached", warm)):
        print(f"  {label:<34} {n / s:6.2f} flights/s  {slow / s:4.1f}x")
    print(f"  largest per-hop |P(faulty) before - after|: {diff:.2e}")


if __name__ == "__main__":
    multiprocessing.freeze_support()
    main()
