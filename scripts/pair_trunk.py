"""A trunk taught on pairs from the fleet what changes between flights and what a fault changes,
for ``diag enroll``'s distance: the issue's conditioned model, conditioned by standardising.

    python scripts/pair_trunk.py --out T [--family F] [--airframes N] [--seed S] [--epochs E]
                                 [--work DIR]

A pair is one airframe's reference (healthy flights of 5 s in its own place) and queries (2 s
flights of it elsewhere: the other of room and free field, another background, a microphone
that moves more; healthy, or with any damage kind heard at 0 dB or more against its own
sound), made as ``diag run enrol`` makes its synthetic drones
(``diag.experiments.enrol.drones``), every query also heard once through propsim's synthetic
distractors at 0 to 20 dB. Starting from the shipped fleet model, each step takes one
airframe: its reference windows' embedding gives a mean and a spread per dimension, each
query window's mean squared standardised distance to it is the score, and a logistic loss on
the score's logarithm (a learnt scale and offset) teaches healthy queries to sit near their
reference and faulty ones far, beside the fleet model's own healthy/faulty loss on every
window, so its fault log-odds keep their meaning. Batch norm keeps the fleet model's
statistics. The file written is a propnet model file like the shipped one, for ``diag enroll
--model T`` or ``trunk: T`` in an enrolment benchmark file.

``--family`` defaults to the shipped model's own family with each member's healthy
unevenness drawn once, as the benchmark's fleet_own draws it (written under ``--work``), so
the airframes are never the benchmark's drones but come from a similar distribution.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from diag.core.features import spectrogram  # noqa: E402
from diag.core.model_file import load_model, save_model  # noqa: E402
from diag.core.shipped_model import shipped_model_path  # noqa: E402
from diag.experiments.enrol.config import SyntheticDrones  # noqa: E402
from diag.experiments.enrol.drones import synthetic_drone  # noqa: E402
from diag.experiments.enrol.methods import windows_of  # noqa: E402
from propsim.datasets.family import FAMILIES, draw_airframes, load_family  # noqa: E402
from propsim.datasets.noise_bank import noise_mix, noisy_copy  # noqa: E402
from propsim.listening.inject import AUDIBLE_SIGNATURE_DB  # noqa: E402

RATE = 16000
REFERENCE_S = 30.0
DRONES = SyntheticDrones(flight_s=5.0, test_s=2.0, healthy_tests=12, faults_per_kind=4,
                         ceiling_faults_per_kind=0)
OWN_UNEVENNESS = {"own_unevenness_db": [-36.0, -6.0], "own_trim_pct": 1.5}


def parse(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True)
    parser.add_argument("--family", default=None, help="default: fleet_uneven, own unevenness")
    parser.add_argument("--airframes", type=int, default=40)
    parser.add_argument("--seed", type=int, default=13, help="the airframes' draw")
    parser.add_argument("--epochs", type=int, default=6)
    parser.add_argument("--lr", type=float, default=1e-4)
    parser.add_argument("--work", default="work/pair_trunk")
    return parser.parse_args(argv)


def family_file(work: Path) -> Path:
    data = yaml.safe_load((FAMILIES / "fleet_uneven.yaml").read_text())
    data = {**data, "name": "fleet_pairs", **OWN_UNEVENNESS}
    data.pop("residual_imbalance_db")
    path = work / "fleet_pairs.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def pair_of(frame, index: int, seed: int, settings) -> dict:
    """One airframe's reference and query windows as spectrograms, and the queries' labels."""
    drone = synthetic_drone(frame, 7_000_003 * seed + 10_007 * index, DRONES, REFERENCE_S)
    audible = [c for c, s in zip(drone.judged.faulty, drone.judged.signature_db)
               if s >= AUDIBLE_SIGNATURE_DB]
    rng = np.random.default_rng([seed, index])
    mix = noise_mix("synthetic", (0.0, 20.0))

    def with_noisy(clips: list) -> list:
        """The clips' 1 s windows, and those of a copy of each in the distractors."""
        noisy = [noisy_copy(np.asarray(c, np.float64), mix, RATE, rng)[0] for c in clips]
        return windows_of(clips + noisy)[0]

    def specs(windows: list) -> torch.Tensor:
        return torch.stack([spectrogram(np.asarray(w, np.float32), settings) for w in windows])

    healthy, faulty = with_noisy(drone.judged.healthy), with_noisy(audible)
    return {"reference": specs(windows_of(drone.enrol_audio)[0]),
            "query": specs(healthy + faulty),
            "faulty": torch.tensor([0.0] * len(healthy) + [1.0] * len(faulty))}


def pair_loss(model, pair: dict, scale: torch.Tensor, offset: torch.Tensor) -> torch.Tensor:
    reference, query = model.embed(pair["reference"]), model.embed(pair["query"])
    centre, spread = reference.mean(0), reference.std(0) + 1e-3
    distance = ((query - centre) / spread).pow(2).mean(1)
    pairs = F.binary_cross_entropy_with_logits(scale * (distance.log() - offset), pair["faulty"])
    labels = torch.cat([torch.zeros(len(reference)), pair["faulty"]]).long()
    own = F.cross_entropy(model.head(torch.cat([reference, query])), labels)
    return pairs + own


def train(model, pairs: list, epochs: int, lr: float, seed: int) -> list:
    torch.manual_seed(seed)
    scale, offset = torch.tensor(1.0, requires_grad=True), torch.tensor(0.0, requires_grad=True)
    optimiser = torch.optim.Adam([*model.parameters(), scale, offset], lr=lr)
    history = []
    for epoch in range(epochs):
        model.train()
        for module in model.modules():  # the fleet model's batch statistics stay
            if isinstance(module, torch.nn.BatchNorm2d):
                module.eval()
        losses = []
        for i in torch.randperm(len(pairs)).tolist():
            loss = pair_loss(model, pairs[i], scale, offset)
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            losses.append(loss.item())
        history.append(float(np.mean(losses)))
        print(f"epoch {epoch + 1}/{epochs}: loss {history[-1]:.4f}", file=sys.stderr)
    return history


def main(argv=None) -> int:
    args = parse(argv)
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    family = load_family(args.family or family_file(work))
    shipped = load_model(shipped_model_path())
    frames = draw_airframes(family, args.airframes, args.seed)
    pairs = []
    for i, frame in enumerate(frames):
        pairs.append(pair_of(frame, i, args.seed, shipped.features))
        print(f"pairs: airframe {i + 1}/{len(frames)}, {len(pairs[-1]['query'])} queries",
              file=sys.stderr)
    model = shipped.model
    history = train(model, pairs, args.epochs, args.lr, args.seed)
    save_model(args.out, model.eval(), "propnet", shipped.features, shipped.classes,
               train_config={**shipped.train_config, "pair_trunk": {
                   "family": str(family.source), "airframes": args.airframes,
                   "seed": args.seed, "epochs": args.epochs, "lr": args.lr,
                   "rebuild": "python scripts/pair_trunk.py"}},
               metrics={"pair_loss": history})
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
