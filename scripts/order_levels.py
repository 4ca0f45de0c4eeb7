"""How loud a healthy real rotor's shaft orders are, against propsim's healthy and damaged ones.

    python scripts/order_levels.py [--realdata DIR] [--work DIR] [--clips N] [--plot FILE]

A broken or unbalanced blade shows as shaft orders that are not multiples of the blade count
(order 1, the once-per-turn tone, above all). Per clip this prints the strongest such order
from 1 to 2 x blades, in dB against the blade-pass tone (``diag.core.baseline.off_blade_order_db``:
the rpm heard, Welch spectrum, quarter-order bands). Real sets: the raw Bebop 2 (3 blades) and
Mambo (2 blades) clips of ../shared/realdata, all healthy. Synthetic: 1 s clips of shipped
airframes of both blade counts, every condition, at medium thrust. Where a real healthy drone
sits among the synthetic damaged rotors, no detector that has not heard that drone can call it
healthy and still catch those faults; fine-tuning on the drone's own clips is what moves it.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from diag.core.baseline import SAMPLE_RATE, off_blade_order_db  # noqa: E402
from propsim.datasets.airframe import AIRFRAMES, CONDITIONS, load_airframe  # noqa: E402
from propsim.datasets.dataset import render_clip  # noqa: E402
from propsim.io.audio import load_audio  # noqa: E402
from propsim.physics.damage import DAMAGE_KINDS  # noqa: E402

REAL = {"bebop": ("alemadi/bebop", 3), "mambo": ("alemadi/membo", 2)}
SYNTHETIC = ("quad_6in_3blade", "micro_3in", "quad_b", "hexa_12in")


def real_levels(realdata: Path, clips: int) -> dict:
    out = {}
    for name, (folder, blades) in REAL.items():
        files = sorted(f for f in (realdata / folder).glob("*.wav")
                       if not f.name.startswith("mixed_"))[:clips]
        out[(f"{name} (real, {blades} blades)", "healthy")] = [
            off_blade_order_db(load_audio(f, SAMPLE_RATE), SAMPLE_RATE, blades) for f in files]
    return out


def synthetic_levels(clips: int) -> dict:
    out = {}
    for name in SYNTHETIC:
        frame = load_airframe(AIRFRAMES / f"{name}.yaml")
        for condition in CONDITIONS + DAMAGE_KINDS:
            out[(f"{name} (propsim, {frame.propeller.blades} blades)", condition)] = [
                off_blade_order_db(render_clip(frame, condition, "medium", seed, 1.0)[0],
                                   SAMPLE_RATE, frame.propeller.blades) for seed in range(clips)]
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--realdata", default=str(ROOT.parent / "shared" / "realdata"))
    parser.add_argument("--clips", type=int, default=12, help="synthetic clips per condition")
    parser.add_argument("--real-clips", type=int, default=331, help="real clips per drone")
    parser.add_argument("--plot", help="also draw the spread of each set into this PNG")
    args = parser.parse_args()
    realdata = Path(args.realdata)
    levels = real_levels(realdata, args.real_clips) if (realdata / "alemadi").is_dir() else {}
    if not levels:
        print(f"no real recordings at {realdata}/alemadi: synthetic sets only", file=sys.stderr)
    levels |= synthetic_levels(args.clips)
    print(f"{'set':<34} {'condition':<14} {'clips':>5} {'p10':>7} {'median':>7} {'p90':>7}  (dB)")
    for (name, condition), values in levels.items():
        p10, p50, p90 = np.percentile(values, [10, 50, 90])
        print(f"{name:<34} {condition:<14} {len(values):>5} {p10:7.1f} {p50:7.1f} {p90:7.1f}")
    if args.plot:
        plot(levels, args.plot)
    return 0


def plot(levels: dict, path: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    names = [f"{n.split(' (')[0]} {c}" + (" (REAL)" if "real" in n else "") for n, c in levels]
    fig, ax = plt.subplots(figsize=(8, 0.28 * len(names) + 1.2))
    ax.boxplot(list(levels.values()), orientation="horizontal", whis=(10, 90), showfliers=False)
    ax.set_yticks(range(1, len(names) + 1), names, fontsize=7)
    ax.set_xlabel("loudest non-blade-pass shaft order re blade-pass tone (dB); box: quartiles, "
                  "whiskers: p10 and p90")
    ax.invert_yaxis()
    fig.tight_layout()
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    sys.exit(main())
