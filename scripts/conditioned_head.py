"""A detector conditioned on the drone's reference, pretrained on pairs from the fleet, against
``diag enroll``'s own score: does learning what changes between flights beat the distance?

    python scripts/conditioned_head.py [--pairs N] [--pairs-family F] [--pairs-seed S]
                                       [--drones N] [--seed K] [--work DIR]

A pair is one airframe's reference (``diag enroll`` on 60 s of its healthy flights) and a
query (another flight of it, elsewhere, healthy or with any damage kind), as
``diag run enrol`` makes its synthetic drones (``diag.experiments.enrol.drones``). Each 1 s
window of a query is described relative to its reference: every dimension of the fleet
model's embedding in units of the drone's enrolled spread (signed, and squared), the
Mahalanobis distance and the fleet model's fault log-odds, each in units of the drone's
held-out healthy spread. A logistic regression on those, trained on the pairs of
``--pairs`` airframes of ``--pairs-family`` (by default the shipped model's own family,
fleet_uneven, drawn afresh: never the benchmark's fleet_own), scores a clip as the mean over
its windows. It is judged on the benchmark's first ``--drones`` fleet_own drones of
benchmark seed ``--seed``, beside ``diag enroll`` (the sum of the two scores, unweighted),
and again trained on the other judged drones alone (leave one drone out), which shows what
a head learnt on the judged family itself would give. It prints ROC-AUC over every fault and
band, and on audible faults, the means over the judged drones (``diag run enrol``'s
``auc_pooled`` and ``auc_audible``).

Each drone's features are saved under ``--work`` and reused by a rerun.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from diag.core.features import spectrogram  # noqa: E402
from diag.core.model_file import load_model  # noqa: E402
from diag.core.shipped_model import shipped_model_path  # noqa: E402
from diag.core.verdict import window_starts  # noqa: E402
from diag.enrolment.enrol import EnrolConfig, enrol  # noqa: E402
from diag.experiments.enrol.config import SNR_BANDS, SyntheticDrones  # noqa: E402
from diag.experiments.enrol.drones import (  # noqa: E402
    hear_through_noise,
    synthetic_drone,
    synthetic_drones,
    write_enrolment,
)
from diag.experiments.enrol.metrics import LOUD_BANDS, auc  # noqa: E402
from propsim.datasets.noise_bank import load_noise_bank  # noqa: E402
from propsim.listening.inject import AUDIBLE_SIGNATURE_DB  # noqa: E402
from propsim.physics.noise_mix import realdata_root  # noqa: E402

ENROL_S = 60.0
HEADS = {"distance and log-odds": ("terms",), "embedding": ("z", "z2"),
         "embedding, distance and log-odds": ("z", "z2", "terms")}
STRENGTHS = (0.001, 0.01)  # the logistic regression's C: the embedding has 256 dimensions


def parse(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", type=int, default=12, help="airframes the head learns from")
    parser.add_argument("--pairs-family", default="fleet_uneven")
    parser.add_argument("--pairs-seed", type=int, default=777)
    parser.add_argument("--drones", type=int, default=10, help="judged fleet_own drones")
    parser.add_argument("--seed", type=int, default=0, help="the benchmark seed of their flights")
    parser.add_argument("--work", default="work/conditioned_head")
    return parser.parse_args(argv)


def drone_features(frame, flights_seed: int, config: SyntheticDrones, seed: int, trunk,
                   bank) -> dict:
    """One drone enrolled as ``diag enroll`` does, and every judged clip's windows described
    against it."""
    drone = synthetic_drone(frame, flights_seed, config, ENROL_S)
    hear_through_noise(drone.judged, bank, SNR_BANDS, seed)
    with tempfile.TemporaryDirectory() as tmp:
        paths = write_enrolment(drone, ENROL_S, Path(tmp) / "enrolment")
        enrol(paths, Path(tmp) / "drone.pt", trunk,
              EnrolConfig(noise="real" if realdata_root() else "synthetic",
                          blades=drone.blades, seed=seed), progress=False)
        detector = load_model(Path(tmp) / "drone.pt").model
    rows: dict = {name: [] for name in ("z", "terms", "clip", "enrolled", "faulty", "band",
                                        "signature_db")}
    for band in SNR_BANDS:
        for part in ("healthy", "faulty"):
            for j, clip in enumerate(drone.judged.bands[band][part]):
                z, terms, enrolled = window_rows(detector, trunk.features, clip)
                rows["z"].append(z)
                rows["terms"].append(terms)
                rows["clip"].append(np.full(len(z), len(rows["enrolled"])))
                rows["enrolled"].append(enrolled)
                rows["faulty"].append(part == "faulty")
                rows["band"].append(band)
                rows["signature_db"].append(drone.judged.signature_db[j] if part == "faulty"
                                            else np.nan)
    return {name: np.concatenate(value) if name in ("z", "terms", "clip") else np.asarray(value)
            for name, value in rows.items()}


@torch.inference_mode()
def window_rows(detector, settings, clip) -> tuple[np.ndarray, np.ndarray, float]:
    """A clip's 1 s windows relative to the drone: the standardised embedding, and the
    distance and fault log-odds in units of the held-out healthy spread; and the enrolled
    detector's own log-odds of the clip."""
    spec = spectrogram(np.asarray(clip, np.float32), settings)[None]
    size = detector.kwargs["window_frames"]
    windows = torch.cat([spec[..., a:a + size] for a in window_starts(spec.shape[-1], size)])
    embedding = detector.trunk.embed(windows)
    terms = detector.in_healthy_units(detector.embedding_scores(embedding))[:, :2]
    return (detector.standardised(embedding).double().numpy(), terms.double().numpy(),
            float(detector(spec)[0, 1]))


def cached_features(folder: Path, members: list, config, seed: int, trunk, bank) -> list:
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for i, (frame, flights_seed) in enumerate(members):
        path = folder / f"{frame.name}.npz"
        if not path.is_file():
            features = drone_features(frame, flights_seed, config, seed, trunk, bank)
            part = path.with_suffix(".part.npz")
            np.savez(part, **features)
            part.replace(path)
            print(f"{folder.name}: {i + 1}/{len(members)} {frame.name}", file=sys.stderr)
        out.append(dict(np.load(path)))
    return out


def inputs(drone: dict, parts: tuple) -> np.ndarray:
    z = drone["z"]
    return np.concatenate([{"z": z, "z2": z ** 2, "terms": drone["terms"]}[p] for p in parts], 1)


def clip_scores(drone: dict, window_scores: np.ndarray) -> np.ndarray:
    clips = len(drone["faulty"])
    return (np.bincount(drone["clip"], window_scores, clips)
            / np.bincount(drone["clip"], minlength=clips))


def figures(drone: dict, scores: np.ndarray) -> tuple[float, float]:
    """ROC-AUC over every fault and band, and on audible faults at SNR >= 0 dB."""
    faulty = drone["faulty"].astype(bool)
    loud = np.isin(drone["band"], LOUD_BANDS)
    heard = faulty & loud & (drone["signature_db"] >= AUDIBLE_SIGNATURE_DB)
    return (auc(scores[~faulty], scores[faulty]),
            auc(scores[~faulty & loud], scores[heard]))


def fitted_head(drones: list, parts: tuple, strength: float):
    from sklearn.linear_model import LogisticRegression

    x = np.concatenate([inputs(d, parts) for d in drones])
    y = np.concatenate([d["faulty"][d["clip"]] for d in drones])
    return LogisticRegression(C=strength, max_iter=3000, class_weight="balanced").fit(x, y)


def head_figures(train: list, judged: list, parts: tuple, strength: float) -> np.ndarray:
    head = fitted_head(train, parts, strength)
    return np.mean([figures(d, clip_scores(d, head.decision_function(inputs(d, parts))))
                    for d in judged], axis=0)


def left_out_figures(judged: list, parts: tuple, strength: float) -> np.ndarray:
    return np.mean([head_figures(judged[:i] + judged[i + 1:], [d], parts, strength)
                    for i, d in enumerate(judged)], axis=0)


def main(argv=None) -> int:
    args = parse(argv)
    trunk = load_model(shipped_model_path())
    bank = load_noise_bank("esc50-test")
    work = Path(args.work)
    judged_config = SyntheticDrones(airframes=args.drones, ceiling_faults_per_kind=0)
    pairs_config = SyntheticDrones(family=args.pairs_family, airframes=args.pairs,
                                   seed=args.pairs_seed, faults_per_kind=6,
                                   ceiling_faults_per_kind=0)
    judged = cached_features(work / f"judged_seed{args.seed}",
                             synthetic_drones(judged_config, args.seed), judged_config,
                             args.seed, trunk, bank)
    pairs = cached_features(work / f"pairs_{Path(args.pairs_family).stem}_{args.pairs_seed}",
                            synthetic_drones(pairs_config, args.seed + 1), pairs_config,
                            args.seed + 1, trunk, bank)
    print(f"{len(judged)} judged fleet_own drones (seed {args.seed}); heads pretrained on "
          f"{len(pairs)} {args.pairs_family} airframes")
    print(f"{'detector':<80} {'ROC-AUC all':>12} {'audible':>8}")
    base = np.mean([figures(d, d["enrolled"]) for d in judged], axis=0)
    print(f"{'diag enroll (distance + log-odds)':<80} {base[0]:>12.3f} {base[1]:>8.3f}")
    for name, parts in HEADS.items():
        for strength in STRENGTHS:
            for how, values in (("pairs", head_figures(pairs, judged, parts, strength)),
                                ("judged family, one left out",
                                 left_out_figures(judged, parts, strength))):
                label = f"head on {name}, C={strength:g} ({how})"
                print(f"{label:<80} {values[0]:>12.3f} {values[1]:>8.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
