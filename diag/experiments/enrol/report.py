"""runs/<name>/report.md of an enrolment benchmark, from ``run.summarise``."""

from __future__ import annotations

from pathlib import Path

from diag.experiments.enrol.config import SNR_BANDS, EnrolExperiment
from diag.experiments.enrol.five_commands import CLIP_S, INJECTED_PER_CLIP, MIN_SIGNATURE_DB
from diag.experiments.enrol.methods import LEFT_OUT, METHODS, THRESHOLDED
from diag.experiments.enrol.plots import plot_enrol
from propsim.io.files import write_text

NAMES = {"enrolled": "diag enroll (ours)", "distance": "its distance alone",
         "fault_logit": "its fault log-odds alone", "stand_in": "its stand-in head alone",
         "naive": "naive nearest neighbour",
         "five_commands": "five commands (fine-tuned)",
         "shaft_orders": "shaft orders, own levels",
         "shaft_lines": "shaft lines at 0.5 Hz, own levels",
         "enrolled_lines": "diag enroll + shaft lines",
         "ceiling": "ceiling: shown this drone broken"}
TARGET_S = "60"  # the amount the targets are stated at
SYNTHETIC_TARGETS = (
    ("auc_audible", 0.97, "ROC-AUC, audible faults (signature >= 0 dB) at SNR >= 0 dB"),
    ("auc_pooled", 0.90, "ROC-AUC, every fault and SNR band"))
LEFT_OUT_TARGET = 0.85  # ROC-AUC of the kinds left out of the stand-ins, mean over kinds
REAL_FALSE_ALARMS = (("false_alarms.raw", 0.02, "raw"),
                     ("false_alarms.20", 0.05, "ESC-50 fold 4 at 20 dB"),
                     ("false_alarms.10", 0.05, "at 10 dB"), ("false_alarms.0", 0.05, "at 0 dB"))
REAL_DETECTION = ("detected_audible", 0.95)
# Detectors are compared where no threshold trades false alarms for detections: a baseline
# that calls more clips faulty catches more faults at its own threshold (the tables show both).
RANKED = ("auc_pooled", "pauc_pooled", "auc_audible", "pauc_audible")


def write_enrol_report(exp: EnrolExperiment, summary: dict, run_dir: Path) -> Path:
    lines = [f"# {exp.name}", "", exp.description.strip(), "",
             f"Seeds: {', '.join(map(str, summary['seeds']))}; each figure the mean over seeds "
             "of the mean over a set's drones (range over seeds in brackets). Thresholds set on "
             f"enrolment audio alone for {exp.false_alarms:.0%} false alarms. Test noise: "
             f"{summary['test_noise']}. Wall time {summary['wall_s']:.0f} s.", ""]
    for name, table in summary["table"].items():
        lines += _set_section(name, table, summary)
    lines += ["## Targets (at 60 s of enrolment, mean over seeds)", "", *_verdicts(summary), "",
              "## Read with care", "",
              "- Faults of a kind never used in enrolment: `diag enroll`'s stand-ins are made of "
              "every kind propsim renders, so each set's 'kinds left out' table refits it "
              "without one kind's stand-ins at a time and judges that kind's faults.",
              "- A real drone's faults are propsim's damage injected into its judged "
              "recordings, the very kind of stand-in `diag enroll` trains on: agreement with "
              "propsim's faults, not real breaks; its kinds-left-out table is the fairer "
              "figure there.",
              "- `distance`, `fault_logit`, `stand_in` and `diag enroll + shaft lines` are ranked "
              "only (no threshold of their own).",
              *_five_commands_note(exp),
              "- The ceiling (synthetic drones) is a logistic regression on the same embedding, "
              f"trained on {exp.synthetic.ceiling_audio_times} times the enrolment audio "
              "(healthy flights in its place, the enrolment's among them) and labelled faulty "
              f"flights of every kind of this drone in its enrolment place "
              f"({exp.synthetic.ceiling_faults_per_kind} per kind): what no owner has. Where it "
              "is low too, the embedding, not the healthy-only method, is what cannot hear the "
              "fault.", ""]
    plot_enrol(summary, NAMES, run_dir / "report.png")
    lines[4:4] = ["![ROC-AUC of every detector](report.png)", ""]
    path = run_dir / "report.md"
    write_text(path, "\n".join(lines) + "\n")
    return path


def _five_commands_note(exp: EnrolExperiment) -> list:
    if "five_commands" not in exp.baselines:
        return []
    return ["- Five commands (fine-tuned): the path before `diag enroll` on the enrolment audio "
            f"alone (`diag import` into {CLIP_S:g} s clips, `propsim fit`, `diag inject` of "
            f"{INJECTED_PER_CLIP} broken blades per clip at {MIN_SIGNATURE_DB:g} dB or louder, "
            f"`diag distract`, `diag finetune` of the trunk for {exp.five_commands_epochs} "
            "epochs; no twin clips), thresholded at P(faulty) = 0.5 "
            "as `diag predict` is. It is trained on propsim's broken blades injected at the rpm "
            "heard, the very stand-ins a real drone's judged faults are: there, it is judged on "
            "the kind of fault it was shown."]


def _set_section(name: str, table: dict, summary: dict) -> list:
    drones = summary["drones"][name]
    if name == "synthetic":
        synthetic = summary["experiment"]["synthetic"]
        where = ("flights in another place (the other of room and outdoors where it fits, "
                 "another background, a microphone that moves more)"
                 if synthetic["judged_in"] == "elsewhere" else
                 "other flights in those same conditions (judged_in: same)")
        lines = [f"## Synthetic drones ({len(drones)} airframes of {synthetic['family']}, never "
                 "pretrained on)", "", "Each enrolled on healthy flights in its own conditions "
                 f"and judged on {where}, every damage kind.", ""]
    else:
        lines = [f"## Real drone: {name}", "", summary["notes"][name], ""]
    head = ("| enrolled | method | AUC all | pAUC all | AUC audible | "
            + " | ".join(f"AUC {b}" for b in SNR_BANDS) + " | false alarms raw | at 0 dB | "
            "audible detected |")
    lines += [head, "|" + "---|" * (head.count("|") - 1)]
    for amount, methods in table.items():
        heard = summary["enrolled_s"][name][amount]
        label = f"{amount} s" + ("" if heard is None or heard["mean"] >= float(amount) - 1
                                 else f" (had {heard['mean']:.0f} s)")
        for m in (m for m in METHODS if m in methods):
            f = methods[m]
            cells = [_cell(f, "auc_pooled"), _cell(f, "pauc_pooled"), _cell(f, "auc_audible"),
                     *(_cell(f, f"auc.{b}") for b in SNR_BANDS)]
            cells += ([_cell(f, "false_alarms.raw"), _cell(f, "false_alarms.0"),
                       _cell(f, "detected_audible")] if m in THRESHOLDED
                      else ["", "", ""])
            lines.append(f"| {label} | {NAMES[m]} | " + " | ".join(cells) + " |")
    lines += ["", *_by_kind(table), "", *_left_out(summary.get(LEFT_OUT, {}).get(name, {})),
              ""]
    return lines


def _left_out(by_amount: dict) -> list:
    """Each kind judged by diag enroll with and without that kind's stand-ins."""
    amount = _shown_amount(by_amount)
    if amount is None or not by_amount[amount]:
        return []
    figures = by_amount[amount]
    kinds = [k.split(".", 1)[1] for k in figures if k.startswith("auc_by_kind.")]
    lines = [f"Kinds left out of the stand-ins, enrolled on {amount} s: ROC-AUC of each kind's "
             "faults (SNR >= 0 dB) by `diag enroll` fitted without that kind's stand-ins:", "",
             "| kind | AUC, kind left out | AUC audible, kind left out |", "|---|---|---|"]
    lines += [f"| {k} | {_cell(figures, f'auc_by_kind.{k}')} | "
              f"{_cell(figures, f'auc_audible_by_kind.{k}')} |" for k in kinds]
    return lines


def left_out_mean(by_amount: dict) -> float | None:
    """The mean over kinds of the kinds-left-out ROC-AUC at the target amount."""
    figures = by_amount.get(TARGET_S, {})
    values = [v["mean"] for k, v in figures.items() if k.startswith("auc_by_kind.")
              and v is not None and v["mean"] is not None]
    return float(sum(values) / len(values)) if values else None


def _shown_amount(by_amount: dict) -> str | None:
    """The enrolment amount a table shows: the targets' where it was run, else the first."""
    return TARGET_S if TARGET_S in by_amount else next(iter(by_amount), None)


def _by_kind(table: dict) -> list:
    """AUC by damage kind and severity half at the target amount, every method."""
    amount = _shown_amount(table)
    keys = sorted(k for k in table[amount]["enrolled"] if k.startswith(("auc_by_kind.",
                                                                        "auc_by_severity.")))
    if not keys:
        return []
    head = "| method | " + " | ".join(k.split(".", 1)[1] for k in keys) + " |"
    lines = [f"AUC by damage kind and severity half (SNR >= 0 dB), enrolled on {amount} s:", "",
             head, "|" + "---|" * (head.count("|") - 1)]
    for m in (m for m in METHODS if m in table[amount]):
        lines.append(f"| {NAMES[m]} | " + " | ".join(_cell(table[amount][m], k) for k in keys)
                     + " |")
    return lines


def _verdicts(summary: dict) -> list:
    out = []
    for name, table in summary["table"].items():
        ours = table.get(TARGET_S, {}).get("enrolled")
        if ours is None:
            continue
        checks = (SYNTHETIC_TARGETS if name == "synthetic" else
                  [(k, t, f"false alarms {w}") for k, t, w in REAL_FALSE_ALARMS]
                  + [(REAL_DETECTION[0], REAL_DETECTION[1], "audible stand-ins detected")])
        for key, target, what in checks:
            value = _value(ours, key)
            lower_is_better = key.startswith("false_alarms")
            met = value is not None and (value <= target if lower_is_better else value >= target)
            sign = "<=" if lower_is_better else ">="
            out.append(f"- {name}: {what}: {_fmt(value, key)} (target {sign} "
                       f"{_fmt(target, key)}): {'met' if met else 'NOT met'}")
        if name == "synthetic":
            value = left_out_mean(summary.get(LEFT_OUT, {}).get(name, {}))
            out.append(f"- {name}: ROC-AUC of the kinds left out of the stand-ins, mean over "
                       f"kinds: {_fmt(value, 'auc')} (target >= {_fmt(LEFT_OUT_TARGET, 'auc')}): "
                       f"{'met' if value is not None and value >= LEFT_OUT_TARGET else 'NOT met'}")
        behind = [key for key in RANKED if not _ahead(table[TARGET_S], key)]
        out.append(f"- {name}: ahead of both baselines in {', '.join(RANKED)}: "
                   + ("yes" if not behind else f"no (behind in {', '.join(behind)})"))
    return out


def _ahead(methods: dict, key: str) -> bool:
    ours = _value(methods["enrolled"], key)
    lower_is_better = key.startswith("false_alarms")
    for baseline in ("naive", "shaft_orders"):
        theirs = _value(methods[baseline], key)
        if ours is None or theirs is None:
            continue
        if (ours > theirs) if lower_is_better else (ours < theirs):
            return False
    return True


def _value(figures: dict, key: str):
    stats = figures.get(key)
    return None if stats is None else stats["mean"]


def _fmt(value, key: str) -> str:
    """A figure as the report writes it: a share of clips in percent, a ranking to 3 places."""
    if value is None:
        return "-"
    return f"{100 * value:.1f}%" if key.startswith(("false_alarms", "detected")) else f"{value:.3f}"


def _cell(figures: dict, key: str) -> str:
    stats = figures.get(key)
    if stats is None:
        return "-"
    spread = (f" [{_fmt(stats['min'], key)}-{_fmt(stats['max'], key)}]" if stats["n"] > 1
              else "")
    return _fmt(stats["mean"], key) + spread
