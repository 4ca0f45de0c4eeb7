"""An enrolment benchmark (``kind: enrol``, enrol.yaml): every drone enrolled on its own healthy
audio and judged on other flights or recordings of it, on the ICSV31 and DCASE protocol.

Loaded with the strict loader of ``propsim.io.schema`` like every experiment
(``diag.experiments.config``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from diag.experiments.config import (
    Drone,
    ExperimentConfig,
    experiment_kind_of,
    recordings_root,
)
from propsim.io.schema import spec

SNR_BANDS = ("raw", "20", "10", "0", "-5")  # how a test clip is heard: raw, or noise at N dB
OPTIONAL_BASELINES = ("five_commands",)  # methods run only when the config's baselines ask


@dataclass(frozen=True)
class SyntheticDrones:
    """Drones drawn from a family no pretraining drew, each enrolled on healthy flights in
    its own conditions and judged on flights elsewhere (another room or outdoors)."""
    family: str = "fleet_own"
    airframes: int = spec(20, ge=0, le=1000)
    seed: int = 2026  # the shipped model's 40 airframes are fleet_uneven's seed 13
    flight_s: float = spec(5.0, ge=1.0, le=60.0)  # one enrolment flight
    test_s: float = spec(2.0, ge=1.0, le=10.0)  # one judged flight
    # where the judged flights are flown: "elsewhere" (the benchmark), or "same", the
    # enrolment's own conditions, which measures what the change of place alone costs
    judged_in: str = spec("elsewhere", choices=("elsewhere", "same"))
    healthy_tests: int = spec(12, ge=2, le=200)
    faults_per_kind: int = spec(4, ge=1, le=100)  # judged flights of every damage kind
    # the ceiling: labelled faulty flights of every kind in the enrolment's own place, which a
    # classifier on the same embedding is trained on beside the enrolment audio; 0: none
    ceiling_faults_per_kind: int = spec(8, ge=0, le=100)
    # ...and healthy audio this many times the enrolment amount (the enrolment's own flights
    # and more of them, in the same place): the ceiling of 25 times the audio
    ceiling_audio_times: int = spec(25, ge=1, le=100)


@dataclass(frozen=True)
class RealDrones:
    """Real drones, each enrolled on some of its recordings and judged on the others (clips of
    one source recording never on both sides)."""
    root: str = "../shared/realdata"
    drones: tuple[Drone, ...] = ()
    enrol_share: float = spec(0.6, gt=0, le=0.9)  # of the source recordings, drawn per seed
    recording_separator: str = "-"  # a clip's file name starts with its recording's name
    augmented_prefix: str = "mixed_"  # clips the dataset authors mixed: never used


@dataclass(frozen=True, kw_only=True)
class EnrolExperiment(ExperimentConfig):
    kind: str = spec("enrol", choices=("enrol",))
    description: str = ""
    enrol_seconds: tuple[float, ...] = (10.0, 60.0, 300.0)
    false_alarms: float = spec(0.01, gt=0, le=0.2)  # the rate each threshold is set for
    synthetic: SyntheticDrones = field(default_factory=SyntheticDrones)
    real: RealDrones = field(default_factory=RealDrones)
    # the judged clips heard through this bank at each SNR band (ESC-50 fold 4: never in
    # enrolment's noise copies); without ../shared the synthetic bank stands in, and says so
    test_noise: str = "esc50-test"
    trunk: str = ""  # the embedding model; "" for the shipped fleet model
    # the optional baselines beside the others (OPTIONAL_BASELINES; [] for none):
    # five_commands, the path of today (diag import, propsim fit, diag inject, diag distract,
    # diag finetune of the trunk on the enrolment audio alone; enrol/five_commands.py), one
    # fine-tuning per drone, amount and seed, the benchmark's costliest row
    baselines: tuple[str, ...] = ("five_commands",)
    five_commands_epochs: int = spec(3, ge=1, le=100)  # diag finetune's epochs, every one run
    seeds: tuple[int, ...] = (0, 1, 2)

    def problem(self):
        if not self.seeds:
            return "seeds", "needs at least one seed"
        if not self.enrol_seconds or min(self.enrol_seconds) < 10.0:
            return "enrol_seconds", "each amount at least 10 s (diag enroll's minimum)"
        if not self.synthetic.airframes and not self.real.drones:
            return "synthetic.airframes", "no drone to judge: give airframes or real.drones"
        unknown = [b for b in self.baselines if b not in OPTIONAL_BASELINES]
        if unknown or len(set(self.baselines)) < len(self.baselines):
            return "baselines", (f"each of {', '.join(OPTIONAL_BASELINES)} at most once, got "
                                 f"{list(self.baselines)}")
        return None

    def recordings_root(self, override: str | Path | None = None) -> Path:
        return recordings_root(self.real.root, override)


def load_enrol_experiment(path: str | Path) -> EnrolExperiment:
    return EnrolExperiment.load(path)


def is_enrol_experiment(path: str | Path | None) -> bool:
    return experiment_kind_of(path) == "enrol"
