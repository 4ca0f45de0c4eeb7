"""``diag watch`` on long recordings: real-time factor before and after blocks, and memory.

    python bench/bench_watch.py [--seconds 60 300] [--rate 48000] [--hop-s 0.1]
                                [--threads 1] [--models propnet paper_cnn]

Writes a synthetic rotor recording (tones, noise, a slow loudness change) of each length as a
16-bit WAV at ``--rate``, then runs it through the detector with an untrained propnet and
paper_cnn and a rule that never fires, so every hop of the file is judged (the worst case: an
alarm ends the run early), two ways side by side:

- before: the path ``diag watch`` had before it streamed (the whole file read and resampled,
  the ring's frames and window made hop by hop, the model on batches of 64 windows);
- after: ``StreamingDetector.run_file`` (blocks, windows a batch at a time from one STFT).

Each run is a fresh process, so its peak resident memory (ru_maxrss) is its own. Prints the
real-time factor (audio seconds per wall second) of both, the speed-up, the factor per second
of CPU time (roughly what an unloaded core gives, since a shared machine stretches wall time)
beside the target of 50x, and both peaks. ``torch.set_num_threads(--threads)``. Not a test:
it prints, it asserts nothing.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import soundfile as sf

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

TARGET_X = 50.0


def write_recording(path: Path, seconds: float, rate: int) -> None:
    """Written a minute at a time, so the bench itself never holds the file."""
    rng = np.random.default_rng(0)
    with sf.SoundFile(path, "w", rate, 1, "PCM_16") as out:
        for start in np.arange(0, seconds, 60.0):
            t = np.arange(int(min(60.0, seconds - start) * rate)) / rate + start
            x = sum(0.1 * np.sin(2 * np.pi * f * t) for f in (80, 160, 320, 1170))
            x = x * (1 + 0.5 * np.sin(2 * np.pi * 0.3 * t)) + 0.02 * rng.standard_normal(len(t))
            out.write(0.8 * x / 1.3)


def before_run_file(detector, path, hop_s: float) -> None:
    """What ``run_file`` did before blocks, for a rule that never fires."""
    from diag.core.verdict import p_faulty
    from diag.online.recording import hop_samples, recording_samples
    from propsim.listening.heard import rotor_heard

    samples = recording_samples(path, detector)
    rate = detector.features.sample_rate
    hop = hop_samples(hop_s, len(samples), rate, path)
    assert rotor_heard(samples, rate).heard
    detector.reset()
    batch = []
    for end in range(hop, len(samples) + 1, hop):
        detector.ring.push(samples[end - hop:end])
        if detector._judges_now():
            batch.append(detector.ring.spectrogram())
        if batch and (end + hop > len(samples) or len(batch) == 64):
            ps = p_faulty(detector.loaded.window_probabilities(batch), detector.loaded.classes)
            for p in ps.tolist():
                assert not detector.rule.update(p)[1]
            batch = []
    detector.reset()


def measure(way: str, name: str, path: str, hop_s: float, threads: int) -> tuple:
    """(wall s, CPU s, peak RSS MB) of one run, in this (fresh) process."""
    os.environ["OMP_NUM_THREADS"] = str(threads)
    import resource

    import torch
    from bench_detect import loaded  # the same untrained models

    from diag.core.features import FeatureSettings
    from diag.online.detect import StreamingDetector
    from diag.online.rules import Cusum

    torch.set_num_threads(threads)
    detector = StreamingDetector(loaded(name, FeatureSettings()), rule=Cusum(1e9))
    t, cpu = time.perf_counter(), time.process_time()
    if way == "before":
        before_run_file(detector, path, hop_s)
    else:
        assert detector.run_file(path, hop_s) is None
    wall, cpu = time.perf_counter() - t, time.process_time() - cpu
    return wall, cpu, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def in_fresh_process(*args) -> tuple:
    with ProcessPoolExecutor(1, multiprocessing.get_context("spawn")) as pool:
        return pool.submit(measure, *args).result()


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seconds", type=float, nargs="+", default=[60.0, 300.0])
    parser.add_argument("--rate", type=int, default=48000)
    parser.add_argument("--hop-s", type=float, nargs="+", default=[0.1],
                        help="watch's --hop-s (0.1)")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (1)")
    parser.add_argument("--models", nargs="+", default=["propnet", "paper_cnn"])
    args = parser.parse_args()
    print(f"diag watch, {args.threads} torch thread(s), {args.rate} Hz 16-bit WAV; "
          f"target {TARGET_X:g}x real time")
    print(f"{'model':<10} {'audio s':>7} {'hop s':>5} {'x before':>9} {'x after':>8} "
          f"{'speed-up':>8} {'x/CPU s before':>14} {'x/CPU s after':>13} {'vs target':>9} "
          f"{'MB before':>9} {'MB after':>8}")
    with tempfile.TemporaryDirectory() as tmp:
        for seconds in args.seconds:
            path = Path(tmp) / f"flight_{seconds:g}.wav"
            write_recording(path, seconds, args.rate)
            for hop_s in args.hop_s:
                for name in args.models:
                    b = in_fresh_process("before", name, str(path), hop_s, args.threads)
                    a = in_fresh_process("after", name, str(path), hop_s, args.threads)
                    print(f"{name:<10} {seconds:>7.0f} {hop_s:>5g} {seconds / b[0]:>9.1f} "
                          f"{seconds / a[0]:>8.1f} {b[0] / a[0]:>7.2f}x {seconds / b[1]:>14.1f} "
                          f"{seconds / a[1]:>13.1f} {seconds / a[1] / TARGET_X:>8.2f}x "
                          f"{b[2]:>9.0f} {a[2]:>8.0f}", flush=True)
            path.unlink()


if __name__ == "__main__":
    main()
