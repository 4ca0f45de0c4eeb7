"""An experiment described in YAML (built-ins in diag/experiments/configs/): data to generate,
protocol, training.

Loaded with the same strict loader as airframes (``propsim.io.schema``): unknown keys, wrong types
and bad values are refused with file, key and reason. Airframes inside are files (from
the working folder), built-in names, or files beside the experiment file. Every kind of
experiment (the paper's here, ``real/config.py``, ``transfer/config.py``) is an
``ExperimentConfig``: the name, the shared tail of fields and the loader are declared there once.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TypeVar

from diag.core.feature_settings import MAX_WINDOW_S
from diag.online.detector_file import MAX_EVERY_N_HOPS
from diag.online.latency_calibration import CRITERIA, DEFAULT_CRITERION
from propsim.datasets.airframe import find_airframe
from propsim.datasets.noise_bank import parse_snr_range
from propsim.io import schema
from propsim.io.errors import UserError
from propsim.io.schema import build, builtin_folder, find_yaml, load_yaml_file, spec, to_dict

EXPERIMENTS = builtin_folder("diag", "experiments", "configs")  # the shipped experiments
# The fields every kind of experiment ends with (``ExperimentConfig``), in this order.
TAIL = ("workers", "data_dir", "runs_dir", "source_file")

E = TypeVar("E", bound="ExperimentConfig")
# Every seed of an experiment (``seed``, ``seeds``, ``*_seed`` at any depth) lies in 0..MAX_SEED:
# the range every seeder of the run takes (numpy's SeedSequence refuses negatives, torch what
# exceeds 64 bits, numpy's legacy and pyroomacoustics' 32 bits), with room for the offsets a run
# adds (flight i of seed s is s + i).
MAX_SEED = 2**32 - 1


@dataclass(frozen=True, kw_only=True)
class ExperimentConfig:
    """What every kind of experiment file has: its name first, and last where it runs (``TAIL``).
    A kind subclasses it with ``@dataclass(frozen=True, kw_only=True)`` and declares only its
    own fields."""
    name: str = spec(slug=True)  # runs/<name>/: a plain name, never a path
    workers: int = spec(2, ge=1)
    data_dir: str = "data"
    runs_dir: str = "runs"
    source_file: str = ""  # set by the loader: the file it was read from

    def __post_init__(self):
        # The loader's slug check names the file; this one guards an experiment made in code.
        if not (isinstance(self.name, str) and schema.SLUG.fullmatch(self.name)
                and ".." not in self.name):
            raise UserError(f"experiment name: must be a plain name (letters, digits, _ . -, "
                            f"at most 80, no path), got {self.name!r}")

    @classmethod
    def load(cls: type[E], path: str | Path) -> E:
        """Read an experiment file of this kind (a file or a built-in name) with the strict
        loader, then resolve the airframes it names and note the file."""
        path = find_experiment(path)
        exp = cls.build_from(load_yaml_file(path), path)
        return replace(exp, **exp.resolved(path), source_file=str(path))

    @classmethod
    def build_from(cls: type[E], data: dict, path: Path) -> E:
        """The file's mapping ``data`` checked and built (a kind adds checks of its own here)."""
        exp = build(cls, data, "", str(path))
        bad = range_problem(exp)
        if bad:
            raise UserError(f"{path}: {bad[0]}: {bad[1]}")
        return exp

    def resolved(self, experiment_file: Path) -> dict:
        """The fields that name airframes, resolved against the experiment file (none here)."""
        return {}

    def to_dict(self) -> dict:
        """The fields as plain types, the kind's own first and ``TAIL`` last, as the summaries
        written before the base existed have them."""
        data = to_dict(self)
        return {**{k: v for k, v in data.items() if k not in TAIL}, **{k: data[k] for k in TAIL}}


def range_problem(config, where: str = "") -> tuple[str, str] | None:
    """(dotted key, reason) of the first seed out of 0..MAX_SEED, or noise SNR range out of
    ``parse_snr_range``'s, in a config at any depth: every kind of experiment is checked at
    load, before its run starts."""
    for f in dataclasses.fields(config):
        value, key = getattr(config, f.name), f"{where}.{f.name}" if where else f.name
        if dataclasses.is_dataclass(value):
            found = range_problem(value, key)
            if found:
                return found
        elif f.name in ("seed", "seeds") or f.name.endswith("_seed"):
            for seed in value if isinstance(value, tuple) else (value,):
                if not 0 <= seed <= MAX_SEED:
                    return key, f"a seed is a whole number from 0 to {MAX_SEED}, got {seed}"
        elif f.name.endswith("snr_db"):
            try:
                parse_snr_range(value)
            except UserError as exc:
                return key, str(exc).removeprefix("noise-snr: ")
    return None


def experiment_kind_of(path: str | Path | None):
    """The ``kind`` an experiment file says (None for none, or for a missing file: that is left
    to the loader, which says why)."""
    if path is None:
        return None
    try:
        path = find_experiment(path)
    except UserError:
        return None
    return load_yaml_file(path).get("kind")  # a mapping, or load_yaml_file says why not


REALDATA_VARIABLE = "PROPDIAG_REALDATA"  # where real recordings are, if not in the file


def recordings_root(configured: str, override: str | Path | None = None) -> Path:
    """Where an experiment's real recordings are: ``override``, else $PROPDIAG_REALDATA, else
    the file's ``configured`` root (a relative root is taken from the working folder, as every
    other path)."""
    return Path(override or os.environ.get(REALDATA_VARIABLE) or configured).resolve()


@dataclass(frozen=True)
class Drone:
    """A real drone's recordings: a folder under the recordings root, and its blade count."""
    folder: str
    blades: int = spec(ge=2, le=6)


@dataclass(frozen=True)
class Clips:
    """Clips per thrust level of each condition."""
    healthy: int = spec(27, ge=1)
    prop_a: int = spec(14, ge=1)
    prop_b: int = spec(14, ge=1)

    def as_counts(self) -> dict:
        return {"healthy": self.healthy, "prop_a": self.prop_a, "prop_b": self.prop_b}


@dataclass(frozen=True)
class Generation:
    clips: Clips = field(default_factory=Clips)
    duration_s: float = spec(6.0, gt=0)
    seed: int = 0


@dataclass(frozen=True)
class Protocol:
    """The paper's protocol: per-class splits of the source, shots on the target, seeds."""
    train_per_class: int = spec(50, ge=1)
    val_per_class: int = spec(15, ge=1)
    test_per_class: int = spec(15, ge=1)
    shots: tuple[int, ...] = (5, 10)  # target clips per class for rows (iii) and (iv)
    target_val_per_class: int = spec(15, ge=1)
    learning_curve: tuple[int, ...] = (0, 2, 5, 10, 20)
    seeds: tuple[int, ...] = (0, 1, 2, 3, 4)

    def problem(self):
        if not self.seeds:
            return "seeds", "needs at least one seed"
        if any(k < 1 for k in self.shots):
            return "shots", "every shot count must be at least 1"
        if any(k < 0 for k in self.learning_curve):
            return "learning_curve", "shot counts cannot be negative"
        return None


@dataclass(frozen=True)
class Training:
    pretrain_epochs: int = spec(25, ge=1)
    scratch_epochs: int = spec(40, ge=1)  # paper_cnn on the source, and from scratch on shots
    finetune_epochs: int = spec(40, ge=1)
    # training crop and paper_cnn's input length; at most MAX_WINDOW_S (the longest window a
    # detector judges: 1e6 s was refused only 17 s later, asking for 127 GB)
    window_s: float = spec(1.0, gt=0, le=MAX_WINDOW_S)
    batch_size: int = spec(32, ge=1)


@dataclass(frozen=True)
class Latency:
    episodes: int = spec(200, ge=0)  # 0 skips the online-detection stage
    flight_s: float = spec(30.0, gt=0)
    shots: int = spec(10, ge=1)  # the fine-tuned model the detector runs
    stream_clips_per_class: int = spec(0, ge=0)  # >0: tune it on detector windows first
    every_n_hops: int = spec(1, ge=1, le=MAX_EVERY_N_HOPS)  # the model every n-th hop (cheaper)
    # upper_95 flies calibration flights enough to show the false-alarm target (6 healthy
    # hours at 0.5 per hour); "rate" takes as many as episodes, for a run too short to show one
    calibrate_by: str = spec(DEFAULT_CRITERION, choices=tuple(CRITERIA))


@dataclass(frozen=True, kw_only=True)
class Experiment(ExperimentConfig):
    """The paper's experiment: pretrain on a synthetic fleet, transfer from source to target."""
    description: str = ""
    source: str = "quad_a"  # the paper's quadrotor A
    target: str = "quad_b"  # B: never seen in pretraining
    fleet: tuple[str, ...] = ()  # synthetic airframes for our pretraining
    paper_data: Generation = field(default_factory=Generation)  # for source and target
    fleet_data: Generation = field(default_factory=Generation)  # per fleet airframe
    protocol: Protocol = field(default_factory=Protocol)
    training: Training = field(default_factory=Training)
    latency: Latency = field(default_factory=Latency)

    def problem(self):
        if not self.fleet:
            return "fleet", "needs at least one airframe to pretrain on"
        if Path(self.target).stem in {Path(f).stem for f in self.fleet}:
            return "fleet", f"must not contain the target airframe {self.target}"
        return None

    def resolved(self, experiment_file: Path) -> dict:
        resolve = lambda p: str(resolve_path(p, experiment_file))  # noqa: E731
        return {"source": resolve(self.source), "target": resolve(self.target),
                "fleet": tuple(resolve(f) for f in self.fleet)}


def load_experiment(path: str | Path | None = None) -> Experiment:
    """Read an experiment file; None means the built-in quickstart."""
    return Experiment.load(path if path is not None else "quickstart")


def find_experiment(name: str | Path) -> Path:
    """An experiment file, or a built-in experiment by name (``quickstart``, ``paper``)."""
    return find_yaml(name, EXPERIMENTS, "experiment")


def resolve_path(name: str, experiment_file: Path) -> Path:
    """An airframe file or built-in name (``propsim.datasets.airframe.find_airframe``), else a file
    beside the experiment file."""
    try:
        return find_airframe(name).resolve()
    except UserError:
        beside = Path(experiment_file).parent / name
        if beside.is_file():
            return beside.resolve()
    raise UserError(f"{experiment_file}: airframe file {name} does not exist")
