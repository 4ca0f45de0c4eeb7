"""torch fp32, ONNX Runtime fp32 and ONNX Runtime int8 side by side, on one thread.

    python bench/bench_onnx.py [--pretrain-epochs N] [--data DIR] [--out DIR]

Data: paper.yaml's ``paper_data`` for quad_a and quad_b (165 clips of 6 s each, made under
``data/`` as ``diag run paper`` makes them, and reused). Model: propnet trained on quad_a's
paper training and validation clips (not the full pipeline's fleet pretraining, which this
machine cannot afford here), then fine-tuned on 5 clips per class of quad_b with 15 per class
for validation, paper.yaml's settings; the rest of quad_b is the paper's test set for 10 clips
(60 per class). int8 is calibrated on those 40 shot and validation clips, never the test set.

Printed per runtime: milliseconds per 0.1 s hop of ``StreamingDetector.update`` (the new STFT
frames, the window, one forward pass) over 30 s of test audio, wall and this process's CPU time
(the second leaves out other jobs on a shared machine), the real-time factor of each, the file
size, the largest |P(faulty) - torch's| over the first 200 judged windows (of the same audio
streamed; and, for the model alone, on the torch ring's own windows), and test accuracy on
whole clips. ``--real DIR``: also every 10th recording in DIR (e.g. the DroneAudioDataset
Bebop folder, all healthy) judged by ORT fp32 and int8: verdicts that agree, max |dP|. Not a
test: it prints, it asserts nothing. ``--untuned``: int8 against fp32 accuracy off the ceiling
(the quad_a model, not fine-tuned, on quad_b's test set). Then the CPU time of each part of a
hop, and where the ONNX files' bytes are.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("PROPDIAG_QUIET", "1")

import numpy as np  # noqa: E402
import soundfile as sf  # noqa: E402
import torch  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from diag.core.data import CLASS_SETS, load_dataset, select_shots, split_counts  # noqa: E402
from diag.core.evaluate import evaluate  # noqa: E402
from diag.core.model_file import load_model  # noqa: E402
from diag.core.numpy_features import clip_spectrogram  # noqa: E402
from diag.core.onnx_export import export_onnx  # noqa: E402
from diag.core.onnx_model import clip_probabilities, load_onnx_model, predict  # noqa: E402
from diag.core.train import TrainConfig, finetune, finetune_config, pretrain  # noqa: E402
from diag.experiments.common import generated  # noqa: E402
from diag.experiments.config import load_experiment  # noqa: E402
from diag.online.detect import StreamingDetector  # noqa: E402

torch.set_num_threads(1)
CLASSES = CLASS_SETS["binary"]
SHOTS, VAL, SEED = 5, 15, 0
HOP = 1600  # 0.1 s at 16 kHz
N_WINDOWS = 200


def make_models(args, exp) -> tuple[Path, object]:
    """(fine-tuned .pt, quad_b's test set), trained once and reused from ``args.out``."""
    source = load_dataset(generated(exp.source, exp.paper_data, args.data, 1))
    target = load_dataset(generated(exp.target, exp.paper_data, args.data, 1))
    p, t = exp.protocol, exp.training
    shots, rest = select_shots(target, SHOTS, CLASSES, SEED)
    val, test = split_counts(rest, [VAL, None], CLASSES, SEED)
    tuned = args.out / "propnet_B_5shots.pt"
    if not tuned.exists():
        a_train, a_val, _ = split_counts(source, [p.train_per_class, p.val_per_class,
                                                  p.test_per_class], CLASSES, SEED)
        on_a = args.out / "propnet_A.pt"
        pretrain([a_train.subset(a_train.clips + a_val.clips)], on_a,
                 TrainConfig(epochs=args.pretrain_epochs, window_s=t.window_s, seed=SEED))
        cfg = finetune_config(seed=SEED, epochs=t.finetune_epochs, window_s=t.window_s,
                              val_per_class=VAL)
        finetune(on_a, target, SHOTS, tuned, cfg)
    return tuned, shots.subset(shots.clips + val.clips), test


def detectors(pt: Path, fp32: Path, int8: Path) -> dict:
    return {"torch fp32": StreamingDetector(load_model(pt)),
            "ORT fp32": StreamingDetector(load_onnx_model(fp32, threads=1)),
            "ORT int8": StreamingDetector(load_onnx_model(int8, threads=1))}


def stream(detector: StreamingDetector, samples: np.ndarray) -> tuple[float, float, np.ndarray]:
    """(wall ms per hop once the window is full, CPU ms per hop, P(faulty) per hop). CPU time
    is this process's: on a machine shared with other jobs it leaves out the time the
    scheduler gave to them, which wall time counts."""
    detector.reset()
    p, t0, c0, timed = [], None, None, 0
    for end in range(HOP, len(samples) + 1, HOP):
        if t0 is None and detector.ring.full:
            t0, c0 = time.perf_counter(), time.process_time()
        p.append(detector.update(samples[end - HOP:end]).p_faulty)
        timed += t0 is not None
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return 1e3 * wall / timed, 1e3 * cpu / timed, np.array(p)


def hop_parts(detector: StreamingDetector, samples: np.ndarray, hops: int = 200) -> dict:
    """CPU ms per hop of each part of ``update``: the new STFT frames (``ring.push``), the
    window's log spectrogram (``ring.spectrogram``) and the model's forward pass."""
    detector.reset()
    chunks = [samples[end - HOP:end] for end in range(HOP, len(samples) + 1, HOP)]
    ring = detector.ring
    for chunk in chunks[:-hops]:
        ring.push(chunk)
    parts = {"frames": 0.0, "window": 0.0, "model": 0.0}
    for chunk in chunks[-hops:]:
        t = time.process_time()
        ring.push(chunk)
        t1 = time.process_time()
        window = ring.spectrogram()
        t2 = time.process_time()
        detector.loaded.window_probabilities([window])
        t3 = time.process_time()
        parts["frames"] += t1 - t
        parts["window"] += t2 - t1
        parts["model"] += t3 - t2
    detector.reset()
    return {k: 1e3 * v / hops for k, v in parts.items()}


def size_parts(path: Path) -> str:
    """Where an ONNX file's bytes are: int8 and fp32 tensors, other tensors, the rest."""
    import onnx
    from onnx import numpy_helper

    model = onnx.load(str(path))
    by_type: dict = {}
    for tensor in model.graph.initializer:
        array = numpy_helper.to_array(tensor)
        by_type[array.dtype.name] = by_type.get(array.dtype.name, 0) + array.nbytes
    tensors = sum(by_type.values())
    listed = ", ".join(f"{k} {v}" for k, v in sorted(by_type.items(), key=lambda kv: -kv[1]))
    return (f"{path.name}: {path.stat().st_size} bytes: tensors {tensors} ({listed}), "
            f"graph, names and metadata {path.stat().st_size - tensors}")


def ring_windows(detector: StreamingDetector, samples: np.ndarray) -> list:
    """The torch ring's own model inputs, the first N_WINDOWS of them."""
    detector.reset()
    windows = []
    for end in range(HOP, len(samples) + 1, HOP):
        detector.ring.push(samples[end - HOP:end])
        if detector.ring.full and len(windows) < N_WINDOWS:
            windows.append(detector.ring.spectrogram())
    detector.reset()
    return windows


def accuracy(model, test) -> float:
    truth = np.array([c.label == "faulty" for c in test.clips])
    if hasattr(model, "session"):
        probs = clip_probabilities(model, [clip_spectrogram(c.path, model.features)
                                           for c in test.clips])
        return float(((probs.argmax(axis=1) == model.classes.index("faulty")) == truth).mean())
    return evaluate(model, test)["accuracy"]


def real_agreement(fp32: Path, int8: Path, folder: Path) -> str:
    """int8 against fp32 on real recordings: the same model, audio it was never tuned on."""
    files = sorted(folder.glob("*.wav"))[::10]
    p = {name: np.array([r["p_faulty"] for r in predict(load_onnx_model(path, threads=1), files)])
         for name, path in (("fp32", fp32), ("int8", int8))}
    agree = ((p["fp32"] > 0.5) == (p["int8"] > 0.5)).mean()
    return (f"real: {len(files)} recordings of {folder}: int8 verdicts agree with fp32 on "
            f"{100 * agree:.1f}%, max |dP| {np.abs(p['fp32'] - p['int8']).max():.3f}, fp32 calls "
            f"{100 * (p['fp32'] > 0.5).mean():.1f}% faulty")


def untuned_accuracy(args, calibration, test) -> str:
    """int8 against fp32 where accuracy is off the ceiling: the quad_a model, not fine-tuned,
    on quad_b's test set (calibrated on the same quad_b clips as the tuned model's int8)."""
    on_a = args.out / "propnet_A.pt"
    fp32 = export_onnx(on_a, args.out / "propnet_A.onnx")
    int8 = export_onnx(on_a, args.out / "propnet_A_int8.onnx", int8=True,
                       calibration=[c.path for c in calibration.clips])
    specs = [clip_spectrogram(c.path, load_model(on_a).features) for c in test.clips]
    truth = np.array([c.label == "faulty" for c in test.clips])
    calls = {}
    for name, path in (("fp32", fp32), ("int8", int8)):
        model = load_onnx_model(path, threads=1)
        calls[name] = clip_probabilities(model, specs).argmax(axis=1) == model.classes.index(
            "faulty")
    acc = {k: 100 * (v == truth).mean() for k, v in calls.items()}
    return (f"untuned (quad_a's model on quad_b's {len(test)} test clips): accuracy fp32 "
            f"{acc['fp32']:.2f}%, int8 {acc['int8']:.2f}% ({acc['int8'] - acc['fp32']:+.2f} "
            f"points), verdicts agree on {100 * (calls['fp32'] == calls['int8']).mean():.1f}%")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pretrain-epochs", type=int, default=10)
    parser.add_argument("--data", type=Path, default=Path("data"))
    parser.add_argument("--out", type=Path, default=Path("runs/bench_onnx"))
    parser.add_argument("--real", type=Path, help="a folder of real recordings")
    parser.add_argument("--untuned", action="store_true",
                        help="also int8 against fp32 for the quad_a model on quad_b's test set")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    exp = load_experiment("paper")
    pt, calibration, test = make_models(args, exp)
    fp32 = export_onnx(pt, args.out / "propnet_B.onnx")
    int8 = export_onnx(pt, args.out / "propnet_B_int8.onnx", int8=True,
                       calibration=[c.path for c in calibration.clips])
    samples = np.concatenate([sf.read(c.path, dtype="float32")[0] for c in test.clips[::12]])
    samples = samples[:30 * 16000]
    runs = detectors(pt, fp32, int8)
    windows = ring_windows(runs["torch fp32"], samples)
    reference = runs["torch fp32"].loaded.window_probabilities(windows)[:, 1]
    sizes = {"torch fp32": pt.stat().st_size, "ORT fp32": fp32.stat().st_size,
             "ORT int8": int8.stat().st_size}
    print(f"quad_b test set: {len(test)} clips of 6 s; streamed: {len(samples) / 16000:.0f} s; "
          f"one thread; {os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}")
    print(f"{'runtime':<12}{'ms/hop':>8}{'x real':>8}{'cpu ms':>8}{'x real':>8}{'KiB':>8}"
          f"{'max|dP| stream':>16}{'max|dP| model':>15}{'accuracy':>10}   speed against torch")
    base, base_p, parts = None, None, {}
    for name, detector in runs.items():
        stream(detector, samples[:5 * 16000])  # warm up
        ms, cpu_ms, p = stream(detector, samples)
        parts[name] = hop_parts(detector, samples)
        judged = np.flatnonzero(~np.isnan(p))[:N_WINDOWS]
        base_p = p if base_p is None else base_p
        base = (ms, cpu_ms) if base is None else base
        own = windows if detector.loaded.backend == "torch" else [w.numpy() for w in windows]
        model_p = detector.loaded.window_probabilities(own)[:, 1]
        print(f"{name:<12}{ms:>8.3f}{100 / ms:>8.0f}{cpu_ms:>8.3f}{100 / cpu_ms:>8.0f}"
              f"{sizes[name] / 1024:>8.0f}{np.abs(p[judged] - base_p[judged]).max():>16.2e}"
              f"{np.abs(model_p - reference).max():>15.2e}"
              f"{100 * accuracy(detector.loaded, test):>9.2f}%"
              f"   {base[0] / ms:.2f}x wall, {base[1] / cpu_ms:.2f}x cpu")
    print("CPU ms per hop by part (new STFT frames, window's log spectrogram, model):")
    for name, part in parts.items():
        print(f"  {name:<12}" + ", ".join(f"{k} {v:.3f}" for k, v in part.items()))
    print(f"int8 / fp32 ONNX size: {sizes['ORT int8'] / sizes['ORT fp32']:.3f}")
    for path in (fp32, int8):
        print("  " + size_parts(path))
    if args.real:
        print(real_agreement(fp32, int8, args.real))
    if args.untuned:
        print(untuned_accuracy(args, calibration, test))


if __name__ == "__main__":
    main()
