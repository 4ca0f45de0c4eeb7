"""streamnet against propnet at equal data, on quickstart-sized synthetic datasets.

    python bench/bench_stream_accuracy.py [--work work/stream_accuracy] [--seeds 0 1]
                                          [--epochs 8]

Two comparisons, each model trained with the same config, data and seed:

- from scratch on quad_a (quickstart's paper_data: 6 healthy, 3 prop_a, 3 prop_b clips of 3 s
  per thrust), tested on quad_a clips of another seed;
- pretrained on quickstart's fleet (racer_5in, quad_13in, hexa_12in; 4/2/2 clips per thrust),
  then fine-tuned on 5 quad_b clips per class and tested on the other quad_b clips.

Prints the test accuracy and ROC AUC of each. Datasets are made once under
``--work`` and reused. Not a test: it prints, it asserts nothing; numbers from so few clips
are noisy (a clip or two is several points).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from diag.core.evaluate import evaluate  # noqa: E402
from diag.core.train import TrainConfig, finetune, finetune_config, pretrain  # noqa: E402
from propsim.datasets.airframe import AIRFRAMES, load_airframe  # noqa: E402
from propsim.datasets.dataset import generate  # noqa: E402

MODELS = ("propnet", "streamnet")
PAPER = {"healthy": 6, "prop_a": 3, "prop_b": 3}
FLEET = {"healthy": 4, "prop_a": 2, "prop_b": 2}


def dataset(work: Path, airframe: str, cells: dict, seed: int) -> Path:
    return generate(load_airframe(AIRFRAMES / f"{airframe}.yaml"), work / f"{airframe}_{seed}",
                    cells, 3.0, seed, progress=False)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--work", type=Path, default=Path("work/stream_accuracy"))
    parser.add_argument("--seeds", type=int, nargs="+", default=[0])
    parser.add_argument("--epochs", type=int, default=8)
    args = parser.parse_args()
    torch.set_num_threads(1)
    args.work.mkdir(parents=True, exist_ok=True)
    quad_a, quad_a_test = dataset(args.work, "quad_a", PAPER, 0), dataset(args.work, "quad_a",
                                                                          PAPER, 10)
    quad_b = dataset(args.work, "quad_b", PAPER, 2)
    fleet = [dataset(args.work, name, FLEET, 1) for name in ("racer_5in", "quad_13in",
                                                              "hexa_12in")]
    print(f"{'comparison':<36} {'seed':>4} {'model':<10} {'accuracy':>8} {'ROC AUC':>7}")
    for seed in args.seeds:
        for name in MODELS:
            cfg = dict(model=name, epochs=args.epochs, seed=seed, progress=False)
            out = args.work / f"{name}_quad_a_{seed}.pt"
            pretrain([quad_a], out, TrainConfig(**cfg))
            row("scratch on quad_a, test quad_a", seed, name, evaluate(out, quad_a_test))
            fleet_model = args.work / f"{name}_fleet_{seed}.pt"
            pretrain(fleet, fleet_model, TrainConfig(**cfg))
            tuned = args.work / f"{name}_quad_b_{seed}.pt"
            result = finetune(fleet_model, quad_b, 5, tuned,
                              finetune_config(epochs=args.epochs, seed=seed, progress=False))
            row("fleet + 5 quad_b shots, test quad_b", seed, name, result["metrics"]["test"])


def row(what: str, seed: int, name: str, metrics: dict) -> None:
    auc = metrics.get("roc_auc") or float("nan")
    print(f"{what:<36} {seed:>4} {name:<10} {metrics['accuracy']:>8.3f} {auc:>7.3f}",
          flush=True)


if __name__ == "__main__":
    main()
