"""Rebuild the fleet model that ships in the package (diag/models/propnet_fleet.pt).

    python scripts/build_fleet_model.py [--out FILE] [--work DIR] [--workers N] [--airframes N]
                                        [--clips-per-cell K] [--epochs E] [--noise BANK|DIR]
                                        [--model propnet|streamnet]

With no options it rebuilds the shipped file from its recipe (diag/experiments/fleet_model/
build.py): the fleet family drawn and generated under --work (reused when already there),
propnet pretrained on it, the recipe recorded inside the model file. The options change the
recipe for experiments; the file then records what was used. Bytes repeat on the same CPU and
torch; the fleet's clips repeat for any --workers.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from diag.experiments.fleet_model.build import FleetModelRecipe, build_fleet_model  # noqa: E402
from propsim.io.console import run_reporting_errors  # noqa: E402

OPTIONS = {"airframes": int, "clips_per_cell": int, "epochs": int, "fleet_seed": int,
           "noise": str, "family": str, "model": str}


def parse(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(ROOT / "diag" / "models" / "propnet_fleet.pt"))
    parser.add_argument("--work", default="work/fleet_model", help="where the fleet is generated")
    parser.add_argument("--workers", type=int, default=2)
    for name, kind in OPTIONS.items():
        parser.add_argument(f"--{name.replace('_', '-')}", type=kind, default=None)
    return parser.parse_args(argv)


def main(argv=None) -> int:
    args = parse(argv)
    changes = {k: getattr(args, k) for k in OPTIONS if getattr(args, k) is not None}
    recipe = dataclasses.replace(FleetModelRecipe(), **changes)

    def build() -> int:
        result = build_fleet_model(recipe, args.work, args.out, args.workers)
        m = result["metrics"]
        print(f"wrote {args.out}: {m['n_train']} training clips, best epoch {m['best_epoch']}, "
              f"validation accuracy {m.get('val_accuracy', float('nan')):.4f}")
        return 0

    return run_reporting_errors("build_fleet_model", build, "nothing was written")


if __name__ == "__main__":
    sys.exit(main())
