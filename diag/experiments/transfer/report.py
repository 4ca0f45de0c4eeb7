"""runs/<name>/report.md of a transfer experiment, from the summary `diag run` computes."""

from __future__ import annotations

from pathlib import Path

from diag.core.architectures import TRAINABLE
from diag.experiments.transfer.config import TransferExperiment
from propsim.io.files import write_text

NAMES = {**{n: f"{n}, pretrained on the fleet" for n in TRAINABLE},
         "baseline": "shaft-order baseline (fleet + shots)"}
SHORT_NAMES = {**{n: n for n in TRAINABLE}, "baseline": "shaft-order baseline"}
CEILING_COLUMN = "ceiling: own pool"  # trained on it alone (the networks from scratch)
LEFT_OUT_NAMES = {**{n: f"{n}, pretrained on the fleet + other pools" for n in TRAINABLE},
                  "baseline": "shaft-order baseline (fleet + other pools + shots)"}


def write_report(exp: TransferExperiment, summary: dict, run_dir: Path) -> Path:
    shots = list(next(iter(summary["learning_curve"].values())))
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
             "## Learning curve", "", "K: target clips per class used for fine-tuning. "
             + _ceiling_note(summary["ceiling"]), "",
             *_table(summary["learning_curve"], shots, ceiling=summary["ceiling"]["accuracy"]),
             "", *(_left_out(left_out, shots) if left_out else []),
             *_bands(summary, shots), *_audible(summary, shots),
             "## Per held-out airframe", ""]
    for name, curve in summary["per_airframe"].items():
        lines += [f"### {name}", "",
                  *_table(curve, shots, ceiling=summary["ceiling"]["per_airframe"][name]), ""]
        if left_out:
            lines += [*_table(left_out["per_airframe"][name], shots, LEFT_OUT_NAMES), ""]
    pretrained = _pretrained(summary)
    lines += [f"## Per condition at K = {at}", "",
              "Share of the test clips of each condition called right (healthy: not faulty).", "",
              *_conditions(summary["by_condition"], at), "",
              "## Models", "", *[f"- `{m}`" for m in pretrained],
              f"- and {len(summary['models']) - len(pretrained)} fine-tuned and ceiling model "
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


def _ceiling_note(ceiling: dict) -> str:
    pools = ", ".join(f"{a}: {n}" for a, n in ceiling["pool_clips"].items())
    return (f"Ceiling: each method trained on the held-out airframe's own pool alone, all of it "
            f"({pools} clips), the networks from scratch for as many epochs as fine-tuning "
            "(no clip held out for validation), tested on the same clips: what the airframe's "
            "own data allows.")


def _bands(summary: dict, shots: list[str]) -> list[str]:
    """Accuracy and ROC-AUC on all test clips and per band of the test noise's drawn SNR."""
    bands = summary["snr_bands"]
    clips = "; ".join(f"{label} dB: {n['healthy']} healthy, {n['faulty']} faulty"
                      for label, n in bands["clips"].items())
    rows = {"all": {"accuracy": summary["learning_curve"],
                    "roc_auc": summary["roc_auc"]["learning_curve"],
                    "ceiling": {f: summary["ceiling"][f] for f in ("accuracy", "roc_auc")}},
            **{f"{label} dB": band for label, band in bands["bands"].items()}}
    return ["## By SNR band", "",
            "Each test clip in the band of its test noise's drawn SNR (drone against noise, "
            "the recipe's `noise_mix.snr_db`). ROC-AUC of P(faulty): healthy against every kind "
            "of damage; mean over the airframes whose band holds both, then over seeds. "
            f"Test clips over all airframes: {clips}.", "",
            "Accuracy in %:", "", *_sliced_table(rows, "accuracy", "SNR band", shots), "",
            "ROC-AUC:", "", *_sliced_table(rows, "roc_auc", "SNR band", shots), ""]


def _audible(summary: dict, shots: list[str]) -> list[str]:
    """Every healthy clip with the faults one could hear, and with the buried ones: where the
    methods fail that could succeed, apart from faults buried in the noise."""
    audible, buried = summary["audible"], summary["buried"]
    heard = "; ".join(f"{a}: {n}" for a, n in audible["faults_heard"].items())
    rows = {f"heard (>= {audible['min_signature_db']:g} dB)": _slice_rows(audible),
            f"buried (< {audible['min_signature_db']:g} dB)": _slice_rows(buried)}
    return ["## Healthy clips and the faults one could hear", "",
            "The same test sets cut in two by each fault's signature against the same clip "
            "without the fault (`propsim.listening.inject.recipe_signature_db`: the added power "
            "at the broken rotor's own shaft orders over the clip's): every healthy clip with "
            f"the faults at or above {audible['min_signature_db']:g} dB (heard), and every "
            f"healthy clip with the others (buried). Faults heard: {heard}. ROC-AUC is the mean "
            "over the airframes with such faults.", "",
            "Accuracy in %:", "", *_sliced_table(rows, "accuracy", "faults", shots), "",
            "ROC-AUC:", "", *_sliced_table(rows, "roc_auc", "faults", shots), ""]


def _slice_rows(part: dict) -> dict:
    return {"accuracy": part["learning_curve"], "roc_auc": part["roc_auc"],
            "ceiling": part["ceiling"]}


def _sliced_table(rows: dict, figure: str, what: str, shots: list[str]) -> list[str]:
    """One figure per method and slice (``rows``: slice -> its curves and ceiling): mean +/-
    standard deviation over seeds at every K and of the ceiling."""
    columns = [f"K={k}" for k in shots] + [CEILING_COLUMN]
    header = [f"| method | {what} | " + " | ".join(columns) + " |",
              "|---|---|" + "---:|" * (len(shots) + 1)]
    body = []
    for m in next(iter(rows.values()))[figure]:
        for name, row in rows.items():
            cells = [row[figure][m][k] for k in shots] + [row["ceiling"][figure][m]]
            body.append(f"| {SHORT_NAMES[m]} | {name} | "
                        + " | ".join(_short(c, figure) for c in cells) + " |")
    return header + body


def _short(stats: dict | None, figure: str) -> str:
    if stats is None:
        return ""
    if figure == "accuracy":
        return f"{100 * stats['mean']:.1f} +/- {100 * stats['std']:.1f}"
    return f"{stats['mean']:.2f} +/- {stats['std']:.2f}"


def _propnet_input(exp: TransferExperiment) -> str:
    if exp.propnet_order_bpf_hz:
        return (f"propnet reads order-tracked clips (constant blade-pass angle, the blade-pass "
                f"tone at {exp.propnet_order_bpf_hz:g} Hz); paper_cnn the plain spectrogram.")
    return "Every network reads the plain spectrogram."


def _table(curve: dict, shots: list[str], names: dict = NAMES,
           ceiling: dict | None = None) -> list[str]:
    """Accuracy per method at every K, and of the ``ceiling`` (per method) when given."""
    extra = [] if ceiling is None else [CEILING_COLUMN]
    header = ["| method | " + " | ".join([f"K={k}" for k in shots] + extra) + " |",
              "|---|" + "---:|" * (len(shots) + len(extra))]
    return header + [f"| {names[m]} | " + " | ".join(
        [_cell(curve[m][k]) for k in shots] + ([_cell(ceiling[m])] if extra else [])) + " |"
                     for m in curve]


def _conditions(by_condition: dict, at: str) -> list[str]:
    conditions = list(next(iter(by_condition.values()))[at])
    header = ["| method | " + " | ".join(conditions) + " |", "|---|" + "---:|" * len(conditions)]
    return header + [f"| {NAMES[m]} | " + " | ".join(_cell(by_condition[m][at][c])
                                                     for c in conditions) + " |"
                     for m in by_condition]


def _cell(stats: dict | None) -> str:
    if stats is None:
        return ""
    return (f"{100 * stats['mean']:.1f} +/- {100 * stats['std']:.1f} "
            f"({100 * stats['min']:.1f})")
