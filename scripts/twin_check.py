"""Print how much closer a fitted twin sounds to the real drones than its base airframe.

For the Bebop 2 and the Mambo of ../shared/realdata (or PROPDIAG_REALDATA): fit a twin with
``propsim.listening.fit`` to the first 20 raw clips, then the log-spectral distance (dB) between the
mean spectrum of the other raw clips and that of 12 clips of the base and of the twin.

    python scripts/twin_check.py [--fit-clips 20] [--out DIR]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from propsim.datasets.airframe import load_airframe
from propsim.listening.fit import (
    _spectrum,
    fit_twin,
    load_recordings,
    log_spectral_distance,
    mean_spectrum,
    write_twin,
)

ROOT = Path(__file__).resolve().parents[1]
DRONES = {"bebop": "quad_9in_3blade", "membo": "micro_3in"}  # folder: base (3 and 2 blades)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fit-clips", type=int, default=20)
    parser.add_argument("--out", help="folder to write the twins' YAML into")
    parser.add_argument("--realdata", default=os.environ.get(
        "PROPDIAG_REALDATA", ROOT.parent / "shared" / "realdata"))
    args = parser.parse_args()
    for name, base_name in DRONES.items():
        files = sorted(p for p in (Path(args.realdata) / "alemadi" / name).glob("*.wav")
                       if not p.name.startswith("mixed_"))
        if len(files) <= args.fit_clips:
            print(f"{name}: not enough clips under {args.realdata}")
            continue
        base = load_airframe(ROOT / "propsim" / "configs" / "airframes" / f"{base_name}.yaml")
        fit = fit_twin(files[: args.fit_clips], base, name=f"{name}_twin")
        freqs, heard = mean_spectrum(load_recordings(files[args.fit_clips:], 16000), 16000)
        far = {label: log_spectral_distance(freqs, heard, _spectrum(frame, 12, 1.0, 7)[1])
               for label, frame in (("base", base), ("twin", fit.twin))}
        print(f"{name}: {fit.summary()}")
        print(f"{name}: held-out {len(files) - args.fit_clips} clips: log-spectral distance "
              f"base {base_name} {far['base']:.2f} dB, twin {far['twin']:.2f} dB")
        if args.out:
            write_twin(fit, Path(args.out) / f"{name}_twin.yaml")


if __name__ == "__main__":
    main()
