"""False alarms of models, zero-shot, on real healthy drones: the share of clips called faulty.

    python scripts/zero_shot_real.py [MODEL.pt ...] [--realdata DIR] [--work DIR]

Default model: the shipped fleet model. Sets, from the DroneAudioDataset in ../shared/realdata
(never copied into the repository; imported under --work, default work/zero_shot): the raw
Parrot Bebop 2 clips, the raw Parrot Mambo clips, and every Mambo clip (the dataset authors'
noise-mixed copies too). Every clip is one verdict (argmax, as diag predict). These clips
measure; they never train a model we ship.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from diag.core.data import load_dataset  # noqa: E402
from diag.core.model_file import load_model  # noqa: E402
from diag.core.shipped_model import shipped_model_path  # noqa: E402
from diag.core.train import FeatureCache  # noqa: E402
from diag.experiments.real.run import flagged  # noqa: E402
from diag.recordings.importer import Settings, audio_files, import_recordings  # noqa: E402

SETS = {"bebop_raw": ("alemadi/bebop", True), "mambo_raw": ("alemadi/membo", True),
        "mambo_all": ("alemadi/membo", False)}


def real_sets(realdata: Path, work: Path) -> dict:
    """Each set imported once (one clip per file) and reused."""
    made = {}
    for name, (folder, raw_only) in SETS.items():
        out = work / name
        if not (out / "manifest.csv").exists():
            files = [f for f in audio_files(realdata / folder)
                     if not (raw_only and f.name.startswith("mixed_"))]
            import_recordings([str(f) for f in files], out,
                              Settings(clip_seconds=60.0, label="healthy"))
        made[name] = load_dataset(out)
    return made


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("models", nargs="*")
    parser.add_argument("--realdata", default=str(ROOT.parent / "shared" / "realdata"))
    parser.add_argument("--work", default="work/zero_shot")
    args = parser.parse_args()
    realdata = Path(args.realdata)
    if not (realdata / "alemadi").is_dir():
        print(f"no real recordings at {realdata}/alemadi; give --realdata", file=sys.stderr)
        return 2
    sets = real_sets(realdata, Path(args.work))
    models = args.models or [str(shipped_model_path())]
    print(f"{'model':<50}" + "".join(f"{s:>12}" for s in sets))
    print(f"{'clips':<50}" + "".join(f"{len(d):>12}" for d in sets.values()))
    for path in models:
        loaded = load_model(path)
        cache = FeatureCache(loaded.features, progress=False)
        shares = [flagged(loaded, d, cache) for d in sets.values()]
        print(f"{path[-50:]:<50}" + "".join(f"{s:>12.1%}" for s in shares))
    return 0


if __name__ == "__main__":
    sys.exit(main())
