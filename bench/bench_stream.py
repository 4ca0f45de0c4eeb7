"""propnet against streamnet, side by side in one run: per-hop CPU time and diag watch.

    python bench/bench_stream.py [--seconds 60] [--rate 16000] [--hops 300]

Untrained models of the default sizes on the default features (a 1 s window, 0.1 s hops),
one thread for torch and ONNX Runtime, and for each model and runtime:

- model ms/hop: the model's own work per hop, in CPU ms: propnet judges the whole window
  (``window_probabilities``), streamnet steps the hop's new frames (3 or 4);
- detector ms/hop: ``StreamingDetector.update`` on a 0.1 s hop, STFT and rule included;
- watch x/CPU s: ``StreamingDetector.run_file`` on a synthetic ``--seconds`` recording, in
  audio seconds per CPU second (the issue's targets: 0.3 ms per hop in ONNX Runtime, 200x).

Not a test: it prints, it asserts nothing. The machine's other load stretches every figure.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
import numpy as np  # noqa: E402
import soundfile as sf  # noqa: E402
import torch  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from diag.core.features import FeatureSettings  # noqa: E402
from diag.core.model_file import load_model, save_model  # noqa: E402
from diag.core.models import build_model, window_arguments  # noqa: E402
from diag.core.onnx_export import export_onnx  # noqa: E402
from diag.core.onnx_model import load_onnx_model  # noqa: E402
from diag.online.detect import StreamingDetector  # noqa: E402
from diag.online.rules import Cusum  # noqa: E402

TARGET_MS, TARGET_X = 0.3, 200.0


def model_file(folder: Path, name: str, settings: FeatureSettings) -> Path:
    torch.manual_seed(0)
    kwargs = {"n_freq": settings.n_bins, **window_arguments(name, settings, 1.0)}
    return save_model(folder / f"{name}.pt", build_model(name, **kwargs).eval(), name,
                      settings, ["healthy", "faulty"], {"window_s": 1.0})


def recording(path: Path, seconds: float, rate: int) -> Path:
    rng = np.random.default_rng(0)
    t = np.arange(int(seconds * rate)) / rate
    x = sum(0.1 * np.sin(2 * np.pi * f * t) for f in (80, 160, 320, 1170))
    x = x * (1 + 0.5 * np.sin(2 * np.pi * 0.3 * t)) + 0.02 * rng.standard_normal(len(t))
    sf.write(path, (0.8 * x / 1.3).astype(np.float32), rate, subtype="PCM_16")
    return path


def cpu_ms(work, repeats: int) -> float:
    work()  # warm
    start = time.process_time()
    for _ in range(repeats):
        work()
    return (time.process_time() - start) / repeats * 1e3


def model_hop(detector: StreamingDetector, x: np.ndarray, hop: int, repeats: int) -> float:
    """The model's work of one hop, after the window has filled."""
    detector.reset()
    for end in range(hop, detector.window_samples + 2 * hop, hop):
        detector.update(x[end - hop:end])
    if detector.stream is None:
        window = [detector.ring.spectrogram()]
        return cpu_ms(lambda: detector.loaded.window_probabilities(window), repeats)
    power, mean_square = detector.ring.new_frames
    return cpu_ms(lambda: detector.stream.push(power, mean_square), repeats)


def detector_hop(detector: StreamingDetector, x: np.ndarray, hop: int, repeats: int) -> float:
    detector.reset()
    ends = range(hop, len(x) + 1, hop)
    for end in list(ends)[:20]:
        detector.update(x[end - hop:end])
    start, n = time.process_time(), 0
    for end in list(ends)[20:20 + repeats]:
        detector.update(x[end - hop:end])
        n += 1
    return (time.process_time() - start) / n * 1e3


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--rate", type=int, default=16000)
    parser.add_argument("--hops", type=int, default=300, help="hops timed per figure (300)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    settings = FeatureSettings()
    print(f"one thread; 1 s window, 0.1 s hop; targets {TARGET_MS} ms per hop in ONNX Runtime, "
          f"{TARGET_X:g}x real time per CPU second")
    print(f"{'model':<10} {'runtime':<12} {'model ms/hop':>12} {'detector ms/hop':>15} "
          f"{'watch x/CPU s':>13}")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        wav = recording(folder / "flight.wav", args.seconds, args.rate)
        x = recording(folder / "hops.wav", 12.0, settings.sample_rate)
        x = sf.read(x, dtype="float32")[0]
        hop = int(round(0.1 * settings.sample_rate))
        for name in ("propnet", "streamnet"):
            pt = model_file(folder, name, settings)
            onnx = export_onnx(pt, folder / f"{name}.onnx")
            for runtime, model in (("torch", load_model(pt)),
                                   ("onnxruntime", load_onnx_model(onnx, threads=1))):
                detector = StreamingDetector(model, rule=Cusum(1e6), calibrated=False)
                per_model = model_hop(detector, x, hop, args.hops)
                per_hop = detector_hop(detector, x, hop, min(args.hops, 80))
                start = time.process_time()
                assert detector.run_file(wav, 0.1) is None
                watch = args.seconds / (time.process_time() - start)
                print(f"{name:<10} {runtime:<12} {per_model:>12.3f} {per_hop:>15.3f} "
                      f"{watch:>13.1f}", flush=True)


if __name__ == "__main__":
    main()
