"""``diag watch`` on long recordings: real-time factor and that memory does not grow with length.

    python bench/bench_watch.py [--seconds 60 300] [--rate 48000] [--hop-s 0.1]

Writes a synthetic rotor recording (tones, noise, a slow loudness change) of each length as a
16-bit WAV at ``--rate``, then runs ``StreamingDetector.run_file`` on it with an untrained
propnet and paper_cnn and a rule that never fires, so every hop of the file is judged (the
worst case: an alarm ends the run early). Prints the real-time factor (audio seconds per wall
second) beside the target of 50x; the same per second of this process's CPU time (roughly what
an unloaded core gives, since a shared machine stretches wall time); and the process's peak
resident memory so far (ru_maxrss), flat as the files grow when memory is bounded.
``torch.set_num_threads(1)``. Not a test: it prints, it asserts nothing.
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import soundfile as sf  # noqa: E402
import torch  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_detect import loaded  # noqa: E402  (the same untrained models)

from diag.core.features import FeatureSettings  # noqa: E402
from diag.online.detect import StreamingDetector  # noqa: E402
from diag.online.rules import Cusum  # noqa: E402

torch.set_num_threads(1)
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


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seconds", type=float, nargs="+", default=[60.0, 300.0])
    parser.add_argument("--rate", type=int, default=48000)
    parser.add_argument("--hop-s", type=float, default=0.1, help="watch's --hop-s (0.1)")
    args = parser.parse_args()
    settings = FeatureSettings()
    print(f"diag watch (run_file), {args.hop_s:g} s hops, one core, {args.rate} Hz 16-bit WAV; "
          f"target {TARGET_X:g}x real time")
    print(f"{'model':<10} {'audio s':>9} {'wall s':>8} {'x real time':>12} {'vs target':>10} "
          f"{'CPU s':>7} {'x per CPU s':>12} {'peak RSS MB':>12}")
    with tempfile.TemporaryDirectory() as tmp:
        for seconds in args.seconds:
            path = Path(tmp) / f"flight_{seconds:g}.wav"
            write_recording(path, seconds, args.rate)
            for name in ("propnet", "paper_cnn"):
                detector = StreamingDetector(loaded(name, settings), rule=Cusum(1e9))
                t, cpu = time.perf_counter(), time.process_time()
                alarm = detector.run_file(path, args.hop_s)
                wall, cpu = time.perf_counter() - t, time.process_time() - cpu
                peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
                assert alarm is None
                x = seconds / wall
                print(f"{name:<10} {seconds:>9.0f} {wall:>8.1f} {x:>12.1f} "
                      f"{x / TARGET_X:>9.2f}x {cpu:>7.1f} {seconds / cpu:>12.1f} {peak:>12.0f}")
            path.unlink()


if __name__ == "__main__":
    main()
