"""``diag latency``'s replay: flights per second before and after, side by side, same flights.

    python bench/bench_latency.py [--model MODEL.pt] [--flights N] [--workers W]
    python bench/bench_latency.py --against TREE [--model MODEL.pt] [--flights N] [--workers W]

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

--against TREE: another checkout of propdiag (``git worktree add --detach ../base COMMIT``)
against this one, each in its own fresh process with PYTHONPATH at its tree, on the same
flights with everything ``diag latency`` measures per flight (P(faulty), the 6 s clips, the
shaft-order metric of the field baselines, the rpm log): an empty cache, then the rendered
flights cached, then flights and P(faulty) cached. It prints flights per second in wall time
and CPU seconds per flight (the processes' own, workers included), which a loaded machine
moves less.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import resource
import subprocess
import sys
import tempfile
import time
from functools import partial
from pathlib import Path

import numpy as np
import torch

# --against runs this file in a child whose propdiag must be the other tree's, not this one's
sys.path.insert(0, os.environ.get("BENCH_TREE", str(Path(__file__).resolve().parents[1])))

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


def latency_measures() -> tuple:
    """What ``diag latency`` computes per reported flight beside P(faulty)."""
    from diag.online import latency
    return (partial(latency._baseline_measure, 6.0), latency._imbalance_measure,
            latency._rpm_measure)


def timed_child(model, flights: int, workers: int, cache: str) -> None:
    """One timed replay in this process (a child of --against): prints its wall seconds."""
    env = PropFaultEnv(airframes=("quad_b",))
    job = ReplayJob(env.settings, env.hop_samples, model, None, 1, cache)
    t = time.perf_counter()
    records = replay_flights(job, range(flights), latency_measures(), workers)
    digest = [float(np.nansum(r["p"])) for r in records]
    tree = str(Path(sys.modules[replay_flights.__module__].__file__).resolve().parents[2])
    print(json.dumps({"wall_s": time.perf_counter() - t, "p_sums": digest, "tree": tree}))


def run_in_tree(tree: Path, model, flights: int, workers: int, cache: Path) -> dict:
    """``timed_child`` in a fresh process whose propdiag is the one in ``tree``."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    env = {**os.environ, "PYTHONPATH": str(tree), "BENCH_TREE": str(tree), "PROPDIAG_QUIET": "1"}
    out = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--child",
                          "--model", str(model), "--flights", str(flights),
                          "--workers", str(workers), "--cache", str(cache)],
                         env=env, cwd=tree, check=True, capture_output=True, text=True).stdout
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    result = json.loads(out.strip().splitlines()[-1])
    assert result["tree"] == str(tree), (result["tree"], tree)  # the other tree's code ran
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {**result, "cpu_s": cpu}


def against(base: Path, model, flights: int, workers: int, tmp: Path) -> None:
    here = Path(__file__).resolve().parents[1]
    rows = {}
    for name, tree in (("before", base.resolve()), ("after", here)):
        cache = tmp / f"cache_{name}"
        cold = run_in_tree(tree, model, flights, workers, cache)
        for judged in cache.glob("*.*.npy"):  # keep the renders, drop the probabilities
            judged.unlink()
        rendered = run_in_tree(tree, model, flights, workers, cache)
        warm = run_in_tree(tree, model, flights, workers, cache)
        rows[name] = (cold, rendered, warm)
    same = all(np.allclose(a["p_sums"], b["p_sums"], rtol=0, atol=1e-4)
               for a, b in zip(rows["before"], rows["after"]))
    print(f"{flights} quad_b flights of 30 s with all diag latency measures per flight; "
          f"{workers} workers; before = {base}")
    print(f"  {'':<30}{'before':>22}{'after':>22}{'speed-up':>10}")
    for i, label in enumerate(("empty cache", "flights cached", "flights + P(faulty) cached")):
        b, a = rows["before"][i], rows["after"][i]
        cells = [f"{flights / r['wall_s']:6.2f}/s {r['cpu_s'] / flights:5.2f} cpu s"
                 for r in (b, a)]
        print(f"  {label:<30}{cells[0]:>22}{cells[1]:>22}"
              f"{b['wall_s'] / a['wall_s']:9.2f}x")
    print(f"  same P(faulty) sums per flight within 1e-4: {same}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", help="model file (default: an untrained propnet)")
    parser.add_argument("--flights", type=int, default=12, help="30 s quad_b flights (12)")
    parser.add_argument("--workers", type=int, default=default_workers())
    parser.add_argument("--against", type=Path, metavar="TREE",
                        help="time this checkout against the one in TREE, each fresh")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--cache", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        return timed_child(args.model, args.flights, args.workers, args.cache)
    with tempfile.TemporaryDirectory() as tmp:
        model = args.model
        if model is None:
            torch.manual_seed(0)
            model = save_model(Path(tmp) / "untrained.pt", build_model("propnet").eval(),
                               "propnet", FeatureSettings(), ["healthy", "faulty"])
        if args.against is not None:
            return against(args.against, Path(model).resolve(), args.flights, args.workers,
                           Path(tmp))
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
