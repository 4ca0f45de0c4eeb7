"""``diag latency``'s replay: flights per second before and after, side by side, same flights.

    python bench/bench_latency.py [--model MODEL.pt] [--flights N] [--workers W]
    python bench/bench_latency.py --against TREE --model MODEL.pt [--episodes N] [--repeat R]
                                  [--after-args="--workers 2"] [--before-model OTHER.pt]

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

--against TREE: the command itself, end to end: ``diag latency --model MODEL --airframe quad_b
--episodes N --json`` (N reported and N calibration flights, every other default: no cache, one
worker, the field baselines where the tree has them; this tree is given TREE's calibration,
rate at 1 false alarm per hour and drift by misses, so both do the same work) run in a fresh
process with PYTHONPATH at TREE (another checkout of propdiag, e.g. ``git worktree add --detach
../base_bd49 bd49f31``, the last commit before issue 14) and then at this tree, ``--repeat``
times in turn. It prints flights per second in wall time and CPU seconds per flight (the
child's own: replay workers, which forkserver starts, are not its children, so with --workers >
1 the CPU row is left out) side by side and their ratio (best run of each), checks that both
flew the same flights (seed and break time of every reported flight) and gave the same alarms,
prints what each chose and measured, and the load average. ``--after-args`` adds options to
this tree's command only (``--after-args="--workers 2"``: with "=", as its value starts with
"--"), shown in the table. ``--before-model OTHER.pt``: TREE judges with this model instead (a
tree older than the kind of --model cannot open it: streamnet against ee4f2f9's propnet); the
flights are still the same, the alarms then differ.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from functools import partial
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this tree's propdiag

from trees import commit, tree_env  # noqa: E402

from diag.core.features import FeatureSettings  # noqa: E402
from diag.core.model_file import save_model  # noqa: E402
from diag.core.models import build_model  # noqa: E402
from diag.online.detect import StreamingDetector, hop_probabilities  # noqa: E402
from diag.online.env import PropFaultEnv  # noqa: E402
from diag.online.latency import _baseline_measure  # noqa: E402
from diag.online.latency_baselines import baseline_alarm  # noqa: E402
from diag.online.replay import ReplayJob, default_workers, replay_flights  # noqa: E402


def before(model, seeds) -> tuple[float, list]:
    torch.set_num_threads(1)
    env, detector = PropFaultEnv(airframes=("quad_b",)), StreamingDetector(model)
    t, ps = time.perf_counter(), []
    for seed in seeds:
        env.reset(seed=seed)
        samples = np.clip(env.unwrapped.flight.samples, -1.0, 1.0).astype(np.float32)
        ps.append(hop_probabilities(detector, samples, env.hop_samples))
        baseline_alarm(detector, samples, 6.0)
    return time.perf_counter() - t, ps


def after(model, seeds, workers, cache, runtime="auto") -> tuple[float, list]:
    env = PropFaultEnv(airframes=("quad_b",))
    job = ReplayJob(env.settings, env.hop_samples, model, None, 1, cache, runtime)
    t = time.perf_counter()
    records = replay_flights(job, seeds, (partial(_baseline_measure, 6.0),), workers)
    return time.perf_counter() - t, [r["p"] for r in records]


def latency_run(tree: Path, model: Path, episodes: int, extra: list) -> dict:
    """``diag latency ... --json`` in a fresh process whose propdiag is the one in ``tree``:
    its wall and CPU seconds and its JSON."""
    env = tree_env(tree)
    argv = [sys.executable, "-m", "diag.cli", "latency", "--model", str(model),
            "--airframe", "quad_b", "--episodes", str(episodes), "--json", *extra]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    out = subprocess.run(argv, env=env, cwd=tree, check=True, capture_output=True, text=True)
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"wall_s": wall, "cpu_s": cpu, "result": json.loads(out.stdout.strip().splitlines()[-1])}


def same_flights(a: dict, b: dict, keys=("seed", "onset_s")) -> bool:
    """Both runs hold the same reported flights (seed and break time; older trees name no
    condition) or, with other ``keys``, the same per-flight outcomes."""
    return [[f.get(k) for k in keys] for f in a["flights"]] == [[f.get(k) for k in keys]
                                                                for f in b["flights"]]


def against(base: Path, model: Path, episodes: int, repeat: int, extra: list,
            tmp: Path, before_model: Path | None = None) -> None:
    here = Path(__file__).resolve().parents[1]
    # A copy of the model: diag latency writes MODEL.detector.json beside it.
    # This tree's defaults calibrate on at least 6 healthy hours by the 95% bound; the same
    # work as TREE's defaults is its old calibration, asked for.
    same_work = ["--calibration-episodes", str(episodes), "--calibrate-by", "rate",
                 "--drift-by", "misses", "--false-alarms-per-hour", "1"]
    trees = {"before": (base.resolve(), []), "after": (here, same_work + extra)}
    models = {"before": before_model or model, "after": model}
    copies = {name: tmp / name / models[name].name for name in trees}
    for name, copy in copies.items():
        copy.parent.mkdir()
        shutil.copy(models[name], copy)
    loads, runs = [os.getloadavg()[0]], {name: [] for name in trees}
    for _ in range(repeat):
        for name, (tree, args) in trees.items():
            runs[name].append(latency_run(tree, copies[name], episodes, args))
            loads.append(os.getloadavg()[0])
    flights = 2 * episodes
    best = {name: min(r, key=lambda x: x["wall_s"]) for name, r in runs.items()}
    b, a = best["before"], best["after"]
    named = model.name if before_model is None else f"{before_model.name} / {model.name}"
    print(f"diag latency --model {named} --airframe quad_b --episodes {episodes} --json: "
          f"{flights} flights of 30 s ({episodes} reported, {episodes} calibration), every "
          f"other default; best of {repeat} run(s), each in a fresh process")
    print(f"  before = {base} ({commit(base)}); after = {here} ({commit(here)})"
          + f" with {' '.join(same_work + extra)} (TREE's calibration)")
    print(f"  {'':<28}{'before':>14}{'after':>14}{'ratio':>10}")
    print(f"  {'wall s':<28}{b['wall_s']:>14.1f}{a['wall_s']:>14.1f}"
          f"{b['wall_s'] / a['wall_s']:>9.2f}x")
    print(f"  {'flights per second (wall)':<28}{flights / b['wall_s']:>14.3f}"
          f"{flights / a['wall_s']:>14.3f}{b['wall_s'] / a['wall_s']:>9.2f}x")
    if "--workers" not in " ".join(extra):  # forkserver's workers are not counted
        print(f"  {'CPU s per flight':<28}{b['cpu_s'] / flights:>14.3f}"
              f"{a['cpu_s'] / flights:>14.3f}{b['cpu_s'] / a['cpu_s']:>9.2f}x")
    for name in trees:
        walls = ", ".join(f"{r['wall_s']:.1f}" for r in runs[name])
        print(f"  {name} runs, wall s: {walls}")
    print(f"  same flights (seed and break time of each reported flight): "
          f"{same_flights(b['result'], a['result'])}; same alarm times, ours and the 6 s "
          f"clips': {same_flights(b['result'], a['result'], ('alarm_s', 'baseline_alarm_s'))}")
    keys = ("drift", "threshold", "median_delay_s", "p95_delay_s", "missed", "false_alarms")
    for name, r in (("before", b), ("after", a)):
        res = r["result"]
        print(f"  {name}: " + ", ".join(f"{k} {_fmt(res.get(k))}" for k in keys))
    print(f"  load average (1 min) during the runs: {min(loads):.2f} to {max(loads):.2f}, "
          f"on {os.cpu_count()} cores")


def _fmt(value) -> str:
    return f"{value:.3g}" if isinstance(value, float) else str(value)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", help="model file (default: an untrained propnet)")
    parser.add_argument("--flights", type=int, default=12, help="30 s quad_b flights (12)")
    parser.add_argument("--workers", type=int, default=default_workers())
    parser.add_argument("--against", type=Path, metavar="TREE",
                        help="diag latency end to end at TREE and here, each fresh")
    parser.add_argument("--episodes", type=int, default=20,
                        help="with --against: diag latency --episodes N (20)")
    parser.add_argument("--repeat", type=int, default=1,
                        help="with --against: runs of each tree, in turn (1); the best counts")
    parser.add_argument("--after-args", default="",
                        help='with --against: options for this tree\'s command only, '
                             'e.g. --after-args="--workers 2"')
    parser.add_argument("--before-model", type=Path, metavar="OTHER",
                        help="with --against: the model TREE judges with (default --model)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        model = args.model
        if model is None:
            torch.manual_seed(0)
            model = save_model(Path(tmp) / "untrained.pt", build_model("propnet").eval(),
                               "propnet", FeatureSettings(), ["healthy", "faulty"])
        if args.against is not None:
            other = args.before_model and args.before_model.resolve()
            return against(args.against, Path(model).resolve(), args.episodes, args.repeat,
                           args.after_args.split(), Path(tmp), other)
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
