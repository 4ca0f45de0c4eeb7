"""An experiment on real recordings (``kind: real``, e.g. real_bebop.yaml).

A user with a few healthy clips of their own drone: pretrain on a synthetic fleet, fit a twin
to at most 20 real clips, fine-tune on those clips, faults injected into them and the twin's
clips, then count false alarms on every other clip of the drone and on drones never heard,
and detections of injected and twin faults on clips held out. Loaded with the strict loader of
``propsim.io.schema``, like the synthetic experiments (``diag.experiments.config``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from diag.experiments.config import (
    Clips,
    Drone,
    ExperimentConfig,
    Generation,
    Training,
    experiment_kind_of,
    recordings_root,
    resolve_path,
)
from propsim.io.schema import Range, spec


@dataclass(frozen=True)
class Recordings:
    root: str = "../shared/realdata"  # relative to the repository root
    drone: Drone = field(default_factory=lambda: Drone("alemadi/bebop", 3))
    others: tuple[Drone, ...] = ()  # drones never heard: false alarms only
    train_clips: int = spec(20, ge=2, le=20)  # a user with at most 20 real clips
    recording_separator: str = "-"  # a clip's file name starts with its recording's name
    augmented_prefix: str = "mixed_"  # clips the dataset authors mixed with other noise


@dataclass(frozen=True, kw_only=True)
class RealExperiment(ExperimentConfig):
    kind: str = spec("real", choices=("real",))
    description: str = ""
    recordings: Recordings = field(default_factory=Recordings)
    base: str = "quad_6in_3blade"  # the twin's starting point
    fleet: tuple[str, ...] = ()
    fleet_data: Generation = field(default_factory=lambda: Generation(Clips(16, 8, 8), 1.0, 1))
    twin_data: Generation = field(default_factory=lambda: Generation(Clips(16, 8, 8), 1.0, 2))
    injected_per_clip: int = spec(8, ge=1)  # faulty stand-ins per real training clip
    # training keeps faults (injected or twin) at least this loud against the clip's own noise
    min_signature_db: float = 0.0
    distracted_per_clip: int = spec(4, ge=1)  # copies of each real clip with a sound added
    # what those copies hear: a noise bank (propsim/datasets/noise_bank.py, e.g. esc50-train or
    # real) at a drawn SNR, or "" for the synthetic distractors (propsim.physics.distractor)
    train_noise: str = ""
    train_noise_snr_db: Range = (-5.0, 20.0)
    # a further held-out set: the drone's raw held-out clips mixed with this bank (e.g.
    # esc50-test, ESC-50 fold 4, never heard in training); "" for none
    test_noise: str = ""
    test_noise_snr_db: Range = (0.0, 20.0)
    training: Training = field(default_factory=Training)
    seeds: tuple[int, ...] = (0,)

    def problem(self):
        if not self.fleet:
            return "fleet", "needs at least one airframe to pretrain on"
        if not self.seeds:
            return "seeds", "needs at least one seed"
        return None

    def recordings_root(self, override: str | Path | None = None) -> Path:
        return recordings_root(self.recordings.root, override)

    def resolved(self, experiment_file: Path) -> dict:
        return {"base": str(resolve_path(self.base, experiment_file)),
                "fleet": tuple(str(resolve_path(f, experiment_file)) for f in self.fleet)}


def load_real_experiment(path: str | Path) -> RealExperiment:
    return RealExperiment.load(path)


def is_real_experiment(path: str | Path | None) -> bool:
    """Does the experiment file say ``kind: real``? (A missing file is left to the loader.)"""
    return experiment_kind_of(path) == "real"
