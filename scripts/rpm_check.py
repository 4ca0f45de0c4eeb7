"""Print how well ``propsim.listening.rpm`` hears the rpm: synthetic clips of every shipped airframe
at every thrust against the simulator's truth, then the real Bebop 2 and Mambo clips (if present).

    python scripts/rpm_check.py [--seeds N] [--realdata DIR]
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from propsim.datasets.airframe import THRUST_LEVELS, load_airframe
from propsim.datasets.dataset import render_clip
from propsim.io.audio import read_audio
from propsim.listening.rpm import track_rpm

ROOT = Path(__file__).resolve().parents[1]
REAL = {"bebop": 3, "membo": 2}  # folder: blades (Bebop 2 three-blade, Mambo two-blade props)


def synthetic(seeds: int) -> None:
    errors, seconds = [], 0.0
    print(f"{'airframe':<16} {'thrust':<7} {'true rpm':>9} {'heard':>9} {'error %':>8}")
    for path in sorted((ROOT / "propsim" / "configs" / "airframes").glob("*.yaml")):
        frame = load_airframe(path)
        for thrust in THRUST_LEVELS:
            for seed in range(seeds):
                samples, sidecar = render_clip(frame, "healthy", thrust, seed, 6.0)
                truth = float(np.mean(sidecar["rotor_rpm"]))
                start = time.perf_counter()
                heard = track_rpm(samples, frame.sample_rate, frame.propeller.blades).median_rpm
                seconds += time.perf_counter() - start
                errors.append(100 * (heard - truth) / truth)
                print(f"{frame.name:<16} {thrust:<7} {truth:9.0f} {heard:9.0f} {errors[-1]:+8.3f}")
    e = np.abs(errors)
    print(f"synthetic: {len(e)} clips, median |error| {np.median(e):.3f}%, worst {e.max():.3f}%, "
          f"{(e > 1).sum()} above 1%; {1000 * seconds / len(e):.1f} ms per 6 s clip")


def real(folder: Path) -> None:
    for name, blades in REAL.items():
        files = sorted(p for p in (folder / "alemadi" / name).glob("*.wav")
                       if not p.name.startswith("mixed_"))
        if not files:
            print(f"{name}: no clips under {folder}")
            continue
        rpm = np.array([track_rpm(*read_audio(p), blades).median_rpm for p in files])
        median = np.median(rpm)
        near = np.abs(rpm / median - 1) < 0.1
        steps = np.abs(np.diff(rpm)) / median * 100  # clip to next clip of the same recording
        q1, q3 = np.percentile(rpm, [25, 75])
        print(f"{name} ({blades} blades): {len(rpm)} raw clips, median {median:.0f} rpm "
              f"(BPF {median * blades / 60:.1f} Hz), quartiles {q1:.0f} to {q3:.0f}, "
              f"{100 * near.mean():.0f}% within 10% of the median, median step from one clip to "
              f"the next {np.median(steps):.1f}%")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=1)
    parser.add_argument("--realdata", default=os.environ.get(
        "PROPDIAG_REALDATA", ROOT.parent / "shared" / "realdata"))
    args = parser.parse_args()
    synthetic(args.seeds)
    real(Path(args.realdata))


if __name__ == "__main__":
    main()
