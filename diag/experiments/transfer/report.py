"""runs/<name>/report.md of a transfer experiment, from the summary `diag run` computes."""

from __future__ import annotations

from pathlib import Path

from diag.experiments.transfer.config import TransferExperiment
from propsim.io.files import write_text

NAMES = {"propnet": "propnet, pretrained on the fleet",
         "paper_cnn": "paper_cnn, pretrained on the fleet",
         "baseline": "shaft-order baseline (fleet + shots)"}
LEFT_OUT_NAMES = {"propnet": "propnet, pretrained on the fleet + other pools",
                  "paper_cnn": "paper_cnn, pretrained on the fleet + other pools",
                  "baseline": "shaft-order baseline (fleet + other pools + shots)"}


def write_report(exp: TransferExperiment, summary: dict, run_dir: Path) -> Path:
    shots = list(summary["learning_curve"]["propnet"])
    at = "10" if "10" in shots else shots[-1]
    left_out = summary.get("leave_one_out")
    lines = [f"# {exp.name}", "", exp.description.strip(), "",
             f"Held-out airframes: {', '.join(summary['targets'])}. "
             f"Seeds: {', '.join(map(str, summary['seeds']))}. "
             f"Wall time {summary['wall_s']:.0f} s. Accuracy in % on each airframe's test set, "
             "mean over the held-out airframes, then mean +/- standard deviation over seeds "
             "(minimum in brackets).", "",
             "Noise mixed in: " + "; ".join(f"{k}: {v}" for k, v in summary["noise"].items())
             + ".", "", _propnet_input(exp), "",
             "## Learning curve", "", "K: target clips per class used for fine-tuning.", "",
             *_table(summary["learning_curve"], shots), "",
             *(_left_out(left_out, shots) if left_out else []),
             *_audible(summary["audible"], shots),
             "## Per held-out airframe", ""]
    for name, curve in summary["per_airframe"].items():
        lines += [f"### {name}", "", *_table(curve, shots), ""]
        if left_out:
            lines += [*_table(left_out["per_airframe"][name], shots, LEFT_OUT_NAMES), ""]
    pretrained = _pretrained(summary)
    lines += [f"## Per condition at K = {at}", "",
              "Share of the test clips of each condition called right (healthy: not faulty).", "",
              *_conditions(summary["by_condition"], at), "",
              "## Models", "", *[f"- `{m}`" for m in pretrained],
              f"- and {len(summary['models']) - len(pretrained)} fine-tuned model "
              "files, listed in metrics.json under `models`", ""]
    path = run_dir / "report.md"
    write_text(path, "\n".join(lines) + "\n")
    return path


def _left_out(left_out: dict, shots: list[str]) -> list[str]:
    """The learning curve with each airframe left out of pretraining, beside the fleet-only
    one: what hearing a few other real-like airframes adds."""
    return ["### Leave one airframe out", "",
            "The same test sets, each airframe's methods pretrained (the baseline: fitted) on "
            "the fleet plus the other held-out airframes' pools, never its own, then given K "
            "of its own clips per class as above.", "",
            *_table(left_out["learning_curve"], shots, LEFT_OUT_NAMES), ""]


def _pretrained(summary: dict) -> list[str]:
    """Every pretrained model file: the fleet's, then each leave-one-out one."""
    left_out = summary.get("leave_one_out", {}).get("pretrained_models", {})
    return [*summary["fleet_models"].values(),
            *(path for models in left_out.values() for path in models.values())]


def _audible(audible: dict, shots: list[str]) -> list[str]:
    """The learning curve on healthy clips and the faults one could hear: where the methods
    fail that could succeed, apart from faults buried in the noise."""
    heard = "; ".join(f"{a}: {n}" for a, n in audible["faults_heard"].items())
    return ["## Healthy clips and the faults one could hear", "",
            f"The same test sets, less the faults under {audible['min_signature_db']:g} dB "
            "against the same clip without the fault "
            "(`propsim.listening.inject.recipe_signature_db`: the added power at the broken "
            "rotor's own shaft orders over the clip's). Faults "
            f"left: {heard}.", "", *_table(audible["learning_curve"], shots), ""]


def _propnet_input(exp: TransferExperiment) -> str:
    if exp.propnet_order_bpf_hz:
        return (f"propnet reads order-tracked clips (constant blade-pass angle, the blade-pass "
                f"tone at {exp.propnet_order_bpf_hz:g} Hz); paper_cnn the plain spectrogram.")
    return "Both networks read the plain spectrogram."


def _table(curve: dict, shots: list[str], names: dict = NAMES) -> list[str]:
    header = ["| method | " + " | ".join(f"K={k}" for k in shots) + " |",
              "|---|" + "---:|" * len(shots)]
    return header + [f"| {names[m]} | " + " | ".join(_cell(curve[m][k]) for k in shots) + " |"
                     for m in curve]


def _conditions(by_condition: dict, at: str) -> list[str]:
    conditions = list(by_condition["propnet"][at])
    header = ["| method | " + " | ".join(conditions) + " |", "|---|" + "---:|" * len(conditions)]
    return header + [f"| {NAMES[m]} | " + " | ".join(_cell(by_condition[m][at][c])
                                                     for c in conditions) + " |"
                     for m in by_condition]


def _cell(stats: dict | None) -> str:
    if stats is None:
        return ""
    return (f"{100 * stats['mean']:.1f} +/- {100 * stats['std']:.1f} "
            f"({100 * stats['min']:.1f})")
