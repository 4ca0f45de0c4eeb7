"""runs/<name>/report.md and its figures, from the summary that `diag run` computes."""

from __future__ import annotations

from pathlib import Path

from diag.experiments.config import Experiment
from propsim.io.files import write_text

# The reference paper's test accuracies (Liu, Chen, Zheng): quadrotor A in-domain, its model on
# B without transfer, and after fine-tuning on 10 and 20 clips of B.
PAPER = {"A": 96.67, "B_no_transfer": 55.00, "B_10_clips": 81.67, "B_20_clips": 91.82}
TARGETS = {"A": 99.0, "B_no_transfer": 90.0, "B_10_clips": 97.0, "B_20_clips": 98.0}
ROW_NAMES = {"A": "(i) trained and tested on A", "B_no_transfer": "(ii) on all of B, no transfer"}
CURVE_NAMES = {"propnet": "propnet, pretrained on the fleet (ours)",
               "paper_cnn_from_A": "paper_cnn fine-tuned from A",
               "paper_cnn_scratch": "paper_cnn from scratch on the shots",
               "baseline": "shaft-order features + logistic regression"}


def write_report(exp: Experiment, summary: dict, seeds: list[dict], run_dir: Path) -> Path:
    figures = [plot_learning_curve(summary, run_dir / "learning_curve.png")]
    confusions = _confusion_figures(seeds[0], run_dir)
    lines = [f"# {exp.name}", "", exp.description.strip(), "",
             f"Seeds: {', '.join(map(str, summary['seeds']))}. "
             f"Wall time {summary['wall_s']:.0f} s. "
             "Accuracy in %, mean +/- standard deviation over seeds (minimum in brackets). "
             f"propnet is pretrained on the fleet once (seed {summary['seeds'][0]}); the seeds "
             "vary the splits, the fine-tuning and the training of paper_cnn.", "",
             "## The paper's protocol", "", *paper_table(summary), "",
             *confusions,
             "## Learning curve on the target", "",
             "Test accuracy on a fixed held-out part of the target, against clips per class "
             "used for fine-tuning (K = 0: no target clip at all).", "",
             *curve_table(summary, exp.protocol.learning_curve), "",
             f"![learning curve]({figures[0].name})", ""]
    if summary.get("latency"):
        from diag.experiments.paper.latency_stage import latency_section
        lines += latency_section(summary["latency"], run_dir)
    lines += ["## Targets", "", *target_lines(summary), ""]
    path = run_dir / "report.md"
    write_text(path, "\n".join(lines) + "\n")
    return path


def paper_table(summary: dict) -> list[str]:
    rows = summary["rows"]
    header = ["| row | paper | paper_cnn (ours, reimplemented) | propnet pipeline (ours) |",
              "|---|---:|---:|---:|"]
    out = []
    for row in rows["propnet"]:
        name = (ROW_NAMES[row] if row in ROW_NAMES
                else f"fine-tuned on {row.split('_')[1]} clips of B")
        paper = PAPER.get(row)
        out.append(f"| {name} | {'' if paper is None else f'{paper:.2f}'} | "
                   f"{_cell(rows['paper_cnn'].get(row))} | {_cell(rows['propnet'][row])} |")
    return header + out


def curve_table(summary: dict, shots) -> list[str]:
    curve = summary["learning_curve"]
    header = ["| method | " + " | ".join(f"K={k}" for k in shots) + " |",
              "|---|" + "---:|" * len(shots)]
    return header + [f"| {CURVE_NAMES.get(name, name)} | "
                     + " | ".join(_cell(points[str(k)]) for k in shots) + " |"
                     for name, points in curve.items()]


def target_lines(summary: dict) -> list[str]:
    """Each of the project's targets for our pipeline, met or missed by how much."""
    ours = summary["rows"]["propnet"]
    out = []
    for row, goal in TARGETS.items():
        if row not in ours or ours[row] is None:
            continue
        got = 100 * ours[row]["mean"]
        verdict = "met" if got >= goal else f"missed by {goal - got:.2f} points"
        out.append(f"- {ROW_NAMES[row] if row in ROW_NAMES else row}: "
                   f"target {goal:.0f}%, got {got:.2f}%: {verdict}")
    curve = summary["learning_curve"]
    behind = [(k, name) for k, point in curve["propnet"].items() for name, other in curve.items()
              if name != "propnet" and other[k] and point and other[k]["mean"] > point["mean"]]
    out.append("- ours at or above every baseline at every K: " + (
        "met" if not behind else "missed at " + ", ".join(f"K={k} ({n})" for k, n in behind)))
    return out


def _confusion_figures(seed: dict, run_dir: Path) -> list[str]:
    """Confusion matrices on B after the most shots, first seed, both pipelines."""
    from diag.core.evaluate import plot_confusion

    lines = []
    for pipeline, result in seed.get("confusion", {}).items():
        path = plot_confusion(result, run_dir / f"confusion_{pipeline}.png")
        lines.append(f"![{pipeline} on B after {result['shots']} shots per class, seed "
                     f"{seed['seed']}]({path.name})")
    return [f"Confusion on B after the most shots (seed {seed['seed']}):", "",
            " ".join(lines), ""] if lines else []


def plot_learning_curve(summary: dict, path: Path) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.0), constrained_layout=True)
    styles = {"propnet": dict(lw=3, marker="o", zorder=5), "baseline": dict(ls="--", marker="s"),
              "paper_cnn_from_A": dict(marker="^"), "paper_cnn_scratch": dict(marker="v")}
    for name, points in summary["learning_curve"].items():
        ks = [int(k) for k, v in points.items() if v]
        means = [100 * points[str(k)]["mean"] for k in ks]
        stds = [100 * points[str(k)]["std"] for k in ks]
        ax.errorbar(ks, means, yerr=stds, capsize=3, label=CURVE_NAMES.get(name, name),
                    **styles.get(name, dict(marker="o")))
    ax.set_xlabel("target clips per class (K)")
    ax.set_ylabel("test accuracy on the target (%)")
    ax.set_ylim(40, 101)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def _cell(stats) -> str:
    if not stats:
        return "n/a"
    return f"{100 * stats['mean']:.2f} +/- {100 * stats['std']:.2f} ({100 * stats['min']:.1f})"
