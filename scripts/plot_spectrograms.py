"""Draw docs/spectrograms.png: a healthy quad_a clip beside prop_a and prop_b clips, same seed.

    python scripts/plot_spectrograms.py [--out docs/spectrograms.png]

Dashed lines mark the broken rotor's shaft orders that are not blade-pass multiples (1x, 3x, 5x):
empty for the healthy rotor, lit for the broken one.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy import signal  # noqa: E402

from propsim.datasets.airframe import load_airframe  # noqa: E402
from propsim.datasets.dataset import render_clip  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(ROOT / "docs" / "spectrograms.png"))
    parser.add_argument("--airframe", default="quad_a", help="file or built-in name")
    args = parser.parse_args()
    frame = load_airframe(args.airframe)
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6), sharey=True, constrained_layout=True)
    for ax, condition in zip(axes, ("healthy", "prop_a", "prop_b")):
        samples, sidecar = render_clip(frame, condition, "medium", 2, 4.0)
        freqs, times, power = signal.spectrogram(samples, frame.sample_rate, nperseg=4096,
                                                 noverlap=3072, window="hann")
        band = freqs <= 800
        db = 10 * np.log10(power[band] + 1e-12)
        ax.pcolormesh(times, freqs[band], db, shading="auto", cmap="magma",
                      vmin=db.max() - 60, vmax=db.max())
        rotor = sidecar["faulty_rotor"] if sidecar["faulty_rotor"] is not None else 0
        shaft = sidecar["rotor_rpm"][rotor] / 60
        for k in (1, 3, 5):
            ax.axhline(k * shaft, color="cyan", lw=0.8, ls="--", alpha=0.8)
        for k in (2, 4, 6):
            ax.axhline(k * shaft, color="white", lw=0.5, ls=":", alpha=0.6)
        title = {"healthy": "healthy", "prop_a": "prop_a (8.6 in)", "prop_b": "prop_b (9.6 in)"}
        ax.set_title(f"{frame.name}, {title[condition]}, rotor {rotor}: {shaft * 60:.0f} rpm")
        ax.set_xlabel("time (s)")
    axes[0].set_ylabel("frequency (Hz)")
    fig.suptitle("cyan: shaft orders 1x 3x 5x (not blade-pass); white: blade-pass 2x 4x 6x",
                 fontsize=9)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=80)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
