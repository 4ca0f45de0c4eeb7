"""A transfer experiment (``kind: transfer``, e.g. transfer.yaml): pretrain on a randomised
fleet, test on airframes the fleet never resembles, outdoors, with held-out real noise.

Loaded with the strict loader of ``propsim.io.schema`` like the other kinds: unknown keys,
wrong types and bad values are refused with file, key and reason.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

from diag.core.architectures import TRAINABLE
from diag.experiments.config import (
    ExperimentConfig,
    Training,
    experiment_kind_of,
    resolve_path,
)
from propsim.io.errors import UserError
from propsim.io.schema import Range, spec
from propsim.listening.inject import AUDIBLE_SIGNATURE_DB


@dataclass(frozen=True)
class FleetData:
    """The pretraining fleet: members drawn from a family, every clip mixed with train noise."""
    family: str = "fleet"
    airframes: int = spec(100, ge=1)
    clips_per_cell: int = spec(2, ge=1)  # healthy per thrust level; as many faulty (fleet.py)
    duration_s: float = spec(2.0, gt=0)
    seed: int = 0
    noise: str = "real"  # propsim/datasets/noise_bank.py: ESC-50 folds 1-3 and the soundscape
    noise_snr_db: Range = (-5.0, 20.0)


@dataclass(frozen=True)
class TargetClips:
    """Clips per thrust level of each condition of a held-out airframe."""
    healthy: int = spec(8, ge=1)
    prop_a: int = spec(1, ge=0)
    prop_b: int = spec(1, ge=0)
    chipped_tip: int = spec(2, ge=0)
    bent_blade: int = spec(2, ge=0)
    added_mass: int = spec(2, ge=0)
    cracked_blade: int = spec(2, ge=0)

    def as_counts(self) -> dict:
        return dict(self.__dict__)


@dataclass(frozen=True)
class TargetData:
    """Per held-out airframe, two datasets made apart (own seeds, own noise), so no recording
    sits on both sides: a pool for the user's shots and a test set."""
    pool: TargetClips = field(default_factory=TargetClips)
    test: TargetClips = field(default_factory=TargetClips)
    duration_s: float = spec(2.0, gt=0)
    pool_seed: int = 101
    test_seed: int = 202
    pool_noise: str = "real"  # what a user's own training clips would hear
    test_noise: str = "esc50-test"  # ESC-50 fold 4, never heard in training
    pool_snr_db: Range = (-5.0, 20.0)
    test_snr_db: Range = (-5.0, 5.0)  # low SNR outdoors


DEFAULT_NETWORKS = ("propnet", "paper_cnn")


@dataclass(frozen=True)
class Protocol:
    learning_curve: tuple[int, ...] = (0, 2, 5, 10, 20)  # shots per class
    val_per_class: int = spec(4, ge=1)  # from the pool, beside the shots
    seeds: tuple[int, ...] = (0, 1, 2)
    # the test set is also scored on its healthy clips and the faults at least this loud
    # against the same clip without the fault (``propsim.listening.inject.recipe_signature_db``)
    audible_db: float = spec(AUDIBLE_SIGNATURE_DB, ge=-60, le=60)
    # the test set also scored per band of the test noise's drawn SNR: target_data.test_snr_db
    # cut into this many bands of equal width (slices.py)
    snr_bands: int = spec(3, ge=1, le=12)
    # each target also scored by networks pretrained (and the baseline fitted) on the fleet plus
    # every other target's pool, never its own: does hearing other real-like airframes help?
    leave_one_out: bool = False

    def problem(self):
        if not self.seeds:
            return "seeds", "needs at least one seed"
        if any(k < 0 for k in self.learning_curve):
            return "learning_curve", "shot counts cannot be negative"
        return None


@dataclass(frozen=True, kw_only=True)
class TransferExperiment(ExperimentConfig):
    kind: str = spec("transfer", choices=("transfer",))
    description: str = ""
    fleet: FleetData = field(default_factory=FleetData)
    targets: tuple[str, ...] = ()  # held-out airframes, each tested on its own
    target_data: TargetData = field(default_factory=TargetData)
    protocol: Protocol = field(default_factory=Protocol)
    training: Training = field(default_factory=Training)
    # propnet's input: 0 the plain spectrogram, else order-tracked clips (FeatureSettings
    # order_bpf_hz). paper_cnn stays on the plain spectrogram: its fixed window is more blade
    # passes than a second of the fleet's slowest rotors holds.
    propnet_order_bpf_hz: float = spec(0.0, ge=0)
    # the networks pretrained, fine-tuned and scored beside the shaft-order baseline
    networks: tuple[str, ...] = DEFAULT_NETWORKS

    def problem(self):
        if not self.targets:
            return "targets", "needs at least one held-out airframe"
        if not self.networks or len(set(self.networks)) != len(self.networks) or any(
                n not in TRAINABLE for n in self.networks):
            return "networks", (f"one or more of {', '.join(TRAINABLE)}, each once; got "
                                f"{list(self.networks)}")
        if self.propnet_order_bpf_hz and not 20 <= self.propnet_order_bpf_hz <= 2000:
            return "propnet_order_bpf_hz", "must be 0 (plain spectrogram) or lie in 20 to 2000 Hz"
        lo, hi = self.target_data.test_snr_db
        if self.protocol.snr_bands > 1 and lo == hi:
            return "protocol.snr_bands", (f"{self.protocol.snr_bands} bands of a test SNR range "
                                          f"that is one point ({lo:g} dB): set 1, or widen "
                                          "target_data.test_snr_db")
        return None

    @classmethod
    def build_from(cls, data: dict, path: Path) -> TransferExperiment:
        leave_one_out = _leave_one_out(data, path)
        exp = super().build_from(data, path)
        if leave_one_out and len(exp.targets) < 2:
            raise UserError(f"{path}: protocol.leave_one_out: needs at least two targets (the "
                            "other targets' pools are what it adds to the fleet)")
        return replace(exp, protocol=replace(exp.protocol, leave_one_out=leave_one_out))

    def resolved(self, experiment_file: Path) -> dict:
        return {"targets": tuple(str(_target(t, experiment_file)) for t in self.targets)}


def load_transfer_experiment(path: str | Path) -> TransferExperiment:
    return TransferExperiment.load(path)


def _leave_one_out(data, path: Path) -> bool:
    """``protocol.leave_one_out`` taken out of the file's ``data`` and checked here, because
    propsim's strict loader reads numbers, text and lists but not true/false."""
    protocol = data.get("protocol") if isinstance(data, dict) else None
    if not isinstance(protocol, dict) or "leave_one_out" not in protocol:
        return False  # build() reports a protocol that is not a mapping
    value = protocol.pop("leave_one_out")
    if not isinstance(value, bool):
        raise UserError(f"{path}: protocol.leave_one_out: expected true or false, got {value!r}")
    return value


def _target(name: str, experiment_file: Path) -> Path:
    """A held-out airframe: a file beside the experiment file first (the shipped outdoor
    variants sit in configs/airframes/), else a file or a built-in name."""
    beside = Path(experiment_file).parent / name
    return beside.resolve() if beside.is_file() else resolve_path(name, experiment_file)


def is_transfer_experiment(path: str | Path | None) -> bool:
    """Does the experiment file say ``kind: transfer``? (A missing file is left to the loader.)"""
    return experiment_kind_of(path) == "transfer"
