"""The recipe of the shipped fleet model and the one function that rebuilds it: draw the fleet
from a family, mix redistributable noise into every clip, pretrain propnet, and record the
recipe inside the model file (``train_config.recipe``).

The shipped weights must not depend on data we may not redistribute: ESC-50 is CC BY-NC and the
DroneAudioDataset has no licence, so the banks that hold them are refused here. Synthetic
distractors are ours; the scikit-maad soundscape is BSD-3 (its notice must then sit beside the
model).
"""

from __future__ import annotations

import hashlib
from dataclasses import asdict, dataclass
from pathlib import Path

from diag.core.train import TrainConfig, pretrain
from propsim.datasets.family import load_family
from propsim.datasets.fleet import generate_fleet
from propsim.datasets.noise_bank import NoiseMix, noise_mix
from propsim.io.errors import UserError

NOT_REDISTRIBUTABLE = {"esc50-train": "ESC-50 is CC BY-NC", "esc50-test": "ESC-50 is CC BY-NC",
                       "real": "it holds ESC-50 (CC BY-NC)"}


@dataclass(frozen=True)
class FleetModelRecipe:
    """What the shipped model is trained on and how (the defaults are the shipped file's)."""
    family: str = "fleet_uneven"
    airframes: int = 40
    clips_per_cell: int = 4  # healthy per thrust level and member; as many faulty
    duration_s: float = 1.0  # as long as the model's window: every clip is one crop
    fleet_seed: int = 13
    noise: str = "synthetic"
    noise_snr_db: tuple[float, float] = (-5.0, 20.0)
    epochs: int = 30
    seed: int = 0
    model: str = "propnet"  # or streamnet (a trunk for streaming enrolment; not the shipped one)
    window_s: float = 1.0
    batch_size: int = 32

    def fleet_folder(self) -> str:
        """The fleet's dataset folder name: what is inside, so a rebuild reuses it."""
        return (f"{Path(self.family).stem}_{self.airframes}x{self.clips_per_cell}_"
                f"{self.duration_s:g}s_{Path(self.noise).name}_seed{self.fleet_seed}")


def build_fleet_model(recipe: FleetModelRecipe, work_dir: str | Path, out: str | Path,
                      workers: int = 2, progress: bool | None = None) -> dict:
    """Generate (or reuse) the recipe's fleet under ``work_dir`` and pretrain ``out`` on it;
    returns ``pretrain``'s result."""
    if recipe.noise in NOT_REDISTRIBUTABLE:
        raise UserError(f"noise: {recipe.noise!r} cannot train a model we ship: "
                        f"{NOT_REDISTRIBUTABLE[recipe.noise]}; use synthetic, soundscape or a "
                        f"folder of noise you may redistribute")
    family = load_family(recipe.family)
    noise = noise_mix(recipe.noise, recipe.noise_snr_db)
    fleet = generate_fleet(family, Path(work_dir) / recipe.fleet_folder(), recipe.airframes,
                           recipe.clips_per_cell, recipe.duration_s, recipe.fleet_seed, workers,
                           progress, noise=noise)
    config = TrainConfig(model=recipe.model, epochs=recipe.epochs, seed=recipe.seed,
                         window_s=recipe.window_s, batch_size=recipe.batch_size,
                         progress=progress)
    return pretrain([fleet], out, config, recipe=recorded(recipe, family.source, noise))


def recorded(recipe: FleetModelRecipe, family_file: str, noise: NoiseMix) -> dict:
    """The recipe as the model file keeps it: the settings, the family file's hash (a changed
    family is a different fleet) and the noise actually mixed (a bank can fall back)."""
    return {**asdict(recipe), "noise_snr_db": list(recipe.noise_snr_db),
            "family_sha256": hashlib.sha256(Path(family_file).read_bytes()).hexdigest(),
            "noise_used": noise.bank.describe(),
            "rebuild": "python scripts/build_fleet_model.py"}
