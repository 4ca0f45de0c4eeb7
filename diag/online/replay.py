"""Fast replay of seeded flights: what ``diag latency`` needs from each flight, in parallel.

The online detector (``detect.StreamingDetector``) computes the new STFT frames of every hop
and judges its window; replaying hundreds of flights that way spends most of its time in
per-hop overhead. Here one flight is transformed once: its STFT frames sit on the same
global grid as the ring's (frame j starts at sample j * hop, counted from take-off), so the
window after hop i is a slice of columns of the whole-flight spectrogram, normalised exactly
as ``FrameRing.spectrogram`` does (unit RMS of the samples under the window, from prefix sums
of squares; mean log power removed). All windows of a flight then go through the model in
batches. The result is the online detector's P(faulty) per hop up to float rounding
(``tests/diag/online/test_replay.py`` holds them together).

Flights are rendered as ``env.reset(seed=...)`` renders them (the same generator from the
seed), in worker processes that each hold the model. With a ``FlightCache`` the rendered
flight and, per detector (weights, features, window), its per-hop P(faulty) are kept by
recipe, so rerunning with another rule, drift or target skips both the render and the model.
"""

from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from multiprocessing import get_context

import numpy as np
import torch
from gymnasium.utils import seeding

from diag.core.model_file import p_faulty
from diag.online.detect import StreamingDetector
from diag.online.flight import Flight, FlightSettings, draw_flight, load_airframes
from diag.online.flight_cache import FlightCache, judge_key
from diag.online.frame_stream import (
    FrameSpan,
    frame_log_power,
    frame_mean_squares,
    span_probabilities,
    streams_frames,
)
from diag.online.window_judge import TorchJudge, window_judge
from propsim.physics.synth import render

BATCH = 32  # windows per forward pass: on one core, 16 to 32 beat 64 and more (cache size)


def window_frames(detector: StreamingDetector, n_samples: int, hop: int) -> tuple:
    """Per judged hop: its index and the first frame of its window, as the online detector
    walks them (windows counted from the first full one, every_n_hops apart)."""
    s = detector.features
    hops = np.arange(1, n_samples // hop + 1)
    done = np.array([s.frames(int(e)) for e in hops * hop])  # frames complete after each hop
    full = np.flatnonzero(done >= detector.n_frames)
    judged = full[::detector.every_n_hops]
    return judged, done[judged] - detector.n_frames


@torch.inference_mode()
def flight_probabilities(detector: StreamingDetector, samples: np.ndarray, hop: int,
                         batch_size: int = BATCH, judge=None) -> np.ndarray:
    """P(faulty) after each whole hop, as ``detect.hop_probabilities`` gives it (NaN where the
    detector does not judge), from one STFT of the whole flight. ``judge``: a
    ``window_judge`` (default: the detector's torch model); a streaming model (streamnet)
    encodes the flight's frames once instead and runs its head per hop (``frame_stream``)."""
    judge = judge or TorchJudge(detector.model)
    s, n = detector.features, detector.n_frames
    samples = np.asarray(samples, np.float32)
    p = np.full(len(samples) // hop, np.nan)
    judged, first = window_frames(detector, len(samples), hop)
    if not len(judged):
        return p
    last = int(first[-1]) + n  # frames needed
    power = detector.ring.maths.band_power(samples[: s.n_fft + (last - 1) * s.hop])  # the ring's
    energy = np.concatenate([[0.0], np.cumsum(samples.astype(np.float64) ** 2)])
    if streams_frames(detector.loaded):  # every frame of the flight encoded once, then heads
        frames = frame_log_power(power, frame_mean_squares(energy, last, s.n_fft, s.hop), s.eps)
        probs = span_probabilities(detector.loaded, FrameSpan(frames, first))
        p[judged] = p_faulty(probs.astype(np.float64), detector.loaded.classes)
        return p
    span = s.n_fft + (n - 1) * s.hop  # samples under one window
    start = first * s.hop
    mean_square = np.maximum((energy[start + span] - energy[start]) / span, 1e-24)
    columns = torch.as_tensor(first)[:, None] + torch.arange(n)
    for lo in range(0, len(judged), batch_size):
        cols = columns[lo:lo + batch_size]
        scale = torch.as_tensor(mean_square[lo:lo + batch_size], dtype=torch.float32)
        windows = power[:, cols].permute(1, 0, 2) / scale[:, None, None]  # (batch, bins, n)
        logp = torch.log10(windows + s.eps)
        logp = logp - logp.mean(dim=(1, 2), keepdim=True)
        probs = judge(logp)
        p[judged[lo:lo + batch_size]] = p_faulty(probs, detector.loaded.classes)
    return p


def severity(recipe: dict) -> float | None:
    """The fraction of the propeller's diameter the break took off (None when healthy)."""
    fault = recipe["fault"]
    return None if fault is None else round(1.0 - fault["length_in"] / recipe["diameter_in"], 6)


def flight_of_seed(settings: FlightSettings, frames: tuple, seed: int,
                   render_recipe=render) -> Flight:
    """The flight ``PropFaultEnv(...).reset(seed=seed)`` draws, bit for bit."""
    rng, _ = seeding.np_random(int(seed))
    return draw_flight(settings, rng, frames, render_recipe)


@dataclass(frozen=True)
class ReplayJob:
    """Everything a worker needs, picklable: the flights' settings and the detector's."""
    settings: FlightSettings
    hop_samples: int
    model: object  # a model file path or a LoadedModel
    window_s: float | None
    every_n_hops: int
    cache_dir: str | None = None
    runtime: str = "auto"  # the model's runtime for the windows (window_judge.RUNTIMES)


_WORKER: dict = {}


def _start_worker(job: ReplayJob, own_process: bool = True) -> None:
    if _WORKER.get("job") is job and _WORKER.get("own_process") == own_process:
        return  # this process already holds the job's detector, judge and cache
    if own_process:
        torch.set_num_threads(1)  # one flight per core: threads inside one would only contend
    detector = StreamingDetector(job.model, job.window_s, every_n_hops=job.every_n_hops)
    cache = None if job.cache_dir is None else FlightCache(job.cache_dir)
    # In this process ONNX Runtime may use every core this process may run on; its own default
    # counts the machine's cores, which oversubscribes a process pinned to fewer (taskset).
    judge = window_judge(detector.loaded, job.runtime, 1 if own_process else default_workers())
    _WORKER.update(job=job, own_process=own_process,
                   frames=load_airframes(job.settings.airframes),
                   detector=detector, render=render if cache is None else cache, cache=cache,
                   judge=judge,
                   judge_key=judge_key(detector.loaded, detector.n_frames, detector.every_n_hops,
                                       job.hop_samples, judge.name))


def _replay_one(task: tuple) -> dict:
    seed, measures = task
    job, detector = _WORKER["job"], _WORKER["detector"]
    flight = flight_of_seed(job.settings, _WORKER["frames"], seed, _WORKER["render"])
    samples = np.clip(flight.samples, -1.0, 1.0).astype(np.float32)  # as the observations
    record = {"seed": int(seed), "onset_s": flight.onset_s, "condition": flight.condition,
              "faulty_rotor": flight.faulty_rotor, "hop_samples": job.hop_samples,
              "sample_rate": flight.sample_rate,
              "severity": severity(flight.recipe),
              "p": _probabilities(detector, flight, samples, job.hop_samples)}
    for measure in measures:
        record.update(measure(detector, flight, samples, job.hop_samples))
    return record


def _probabilities(detector, flight, samples, hop) -> np.ndarray:
    cache = _WORKER["cache"]
    compute = lambda: flight_probabilities(detector, samples, hop,  # noqa: E731
                                           judge=_WORKER["judge"])
    return compute() if cache is None else cache.probabilities(flight.recipe,
                                                                _WORKER["judge_key"], compute)


class Replayer:
    """Replays flights of one job, again and again (``run``), in this process or in worker
    processes started once: a worker's start (torch, the model, its trace for ONNX Runtime)
    takes about a second, and ``diag latency`` replays its calibration flights, its reported
    flights and maybe a top-up. Use it as a context manager."""

    def __init__(self, job: ReplayJob, workers: int = 1):
        self.job, self.workers, self.pool = job, int(workers), None

    def __enter__(self) -> Replayer:
        if self.workers > 1:
            # forkserver: a fork of a process whose torch threads already ran can hang
            self.pool = ProcessPoolExecutor(self.workers, get_context("forkserver"),
                                            initializer=_start_worker, initargs=(self.job,))
        return self

    def __exit__(self, *exc) -> None:
        if self.pool is not None:
            self.pool.shutdown()

    def run(self, seeds, measures=(), bar=None) -> list:
        """One record per seed, in seed order (see ``replay_flights``)."""
        tasks = [(int(s), tuple(measures)) for s in seeds]
        if self.pool is None or len(tasks) < 2:
            _start_worker(self.job, own_process=False)
            return [_tick(bar, _replay_one(t)) for t in tasks]
        return [_tick(bar, r) for r in self.pool.map(_replay_one, tasks, chunksize=4)]


def replay_flights(job: ReplayJob, seeds, measures=(), workers: int = 1, bar=None) -> list:
    """One record per seed, in seed order: onset, condition, per-hop P(faulty), and whatever
    each ``measure(detector, flight, samples, hop) -> dict`` adds. ``workers`` > 1 spreads the
    flights over processes; the records do not depend on the count."""
    seeds = [int(s) for s in seeds]
    with Replayer(job, min(workers, len(seeds))) as replayer:  # no idle workers to start
        return replayer.run(seeds, measures, bar)


def worker_judge():
    """The window judge of this replay process, for a measure that judges windows too (None
    outside a replay)."""
    return _WORKER.get("judge")


def default_workers() -> int:
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
               else os.cpu_count() or 1)


def _tick(bar, record):
    if bar is not None:
        bar.update()
    return record
