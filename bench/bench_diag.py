"""diag speed: features + inference per 1 s window on one core, and training clips per second.

    python bench/bench_diag.py

paper_cnn beside propnet. Inference: a 1 s, 16 kHz window of a quad_a clip through the
default features (Hann STFT, n_fft 2048, hop 512, 20 to 4000 Hz) and the model, with
torch.set_num_threads(1); median of many runs. Target: under 5 ms per window.
Training: forward, backward and an AdamW step on batches of 32 one-second crops (the
training default), all cores torch uses by default. Not a test: it prints, it asserts nothing.
"""

from __future__ import annotations

import json
import statistics
import sys
import time
from pathlib import Path

import torch
import torch.nn.functional as F

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from diag.core.features import FeatureSettings, spectrogram  # noqa: E402
from diag.core.models import build_model, count_parameters  # noqa: E402
from propsim.datasets.airframe import load_airframe  # noqa: E402
from propsim.datasets.dataset import render_clip  # noqa: E402

TARGET_MS = 5.0


def models(settings: FeatureSettings) -> dict:
    frames = settings.frames_for_seconds(1.0)
    return {"paper_cnn": build_model("paper_cnn", n_freq=settings.n_bins, n_frames=frames),
            "propnet": build_model("propnet", n_freq=settings.n_bins)}


def window_ms(model, samples, settings, repeats: int = 200) -> float:
    """Median wall time of features + forward for one window, milliseconds."""
    model.eval()
    times = []
    with torch.no_grad():
        for i in range(repeats + 20):
            start = time.perf_counter()
            model(spectrogram(samples, settings).unsqueeze(0)).softmax(dim=1)
            if i >= 20:  # warm-up runs excluded
                times.append(time.perf_counter() - start)
    return 1000 * statistics.median(times)


def training_clips_per_s(model, settings, batch: int = 32, steps: int = 15) -> float:
    frames = settings.frames_for_seconds(1.0)
    x = torch.randn(batch, settings.n_bins, frames)
    y = torch.randint(0, 2, (batch,))
    opt = torch.optim.AdamW(model.parameters(), lr=1e-3)
    model.train()
    for i in range(steps + 3):
        if i == 3:
            start = time.perf_counter()
        loss = F.cross_entropy(model(x), y)
        opt.zero_grad()
        loss.backward()
        opt.step()
    return steps * batch / (time.perf_counter() - start)


def main() -> None:
    settings = FeatureSettings()
    frame = load_airframe(ROOT / "propsim" / "configs" / "airframes" / "quad_a.yaml")
    samples, _ = render_clip(frame, "prop_a", "medium", seed=0, duration_s=1.0)
    torch.manual_seed(0)
    nets = models(settings)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    latency = {name: window_ms(m, samples, settings) for name, m in nets.items()}
    torch.set_num_threads(threads)
    training = {name: training_clips_per_s(m, settings) for name, m in nets.items()}
    print(f"features: {settings.n_bins} bins x {settings.frames_for_seconds(1.0)} frames per 1 s "
          f"window (n_fft {settings.n_fft}, hop {settings.hop})")
    print(f"{'':40}{'paper_cnn':>12}{'propnet':>12}{'ratio':>8}")
    print(f"{'parameters':40}{count_parameters(nets['paper_cnn']):>12,}"
          f"{count_parameters(nets['propnet']):>12,}")
    print(f"{'features+inference, ms / 1 s (1 core)':40}{latency['paper_cnn']:>12.2f}"
          f"{latency['propnet']:>12.2f}{latency['propnet'] / latency['paper_cnn']:>8.2f}")
    print(f"{f'training, clips/s ({threads} threads)':40}{training['paper_cnn']:>12.0f}"
          f"{training['propnet']:>12.0f}{training['propnet'] / training['paper_cnn']:>8.2f}")
    met = all(v < TARGET_MS for v in latency.values())
    print(f"target < {TARGET_MS:g} ms per window: {'met by both' if met else 'MISSED'}")
    print_paper_wall_time()


def print_paper_wall_time() -> None:
    """paper.yaml takes many minutes, so this reads the wall time of the last run instead."""
    metrics = Path("runs/paper/metrics.json")
    if not metrics.exists():
        print("paper.yaml wall time: not measured here; run `diag run configs/experiments/"
              "paper.yaml` (target: under 15 minutes on 2 cores), then this bench again")
        return
    summary = json.loads(metrics.read_text())
    print(f"paper.yaml wall time (last run, {metrics}): {summary['wall_s'] / 60:.1f} min for "
          f"{len(summary['seeds'])} seeds (target: under 15 min on 2 cores); seeds alone "
          f"{sum(t or 0 for t in summary['seed_wall_s']) / 60:.1f} min, counting any that an "
          "earlier, interrupted run finished")


if __name__ == "__main__":
    main()
