"""runs/<name>/report.md and its figures, from the summary that `diag run` computes."""

from __future__ import annotations

from pathlib import Path

from diag.experiments.config import Experiment
from propsim.io.files import write_figure, write_text

# The reference paper's test accuracies (Liu, Chen, Zheng): quadrotor A in-domain, its model on
# B without transfer, and after fine-tuning on 10 and 20 clips of B.
PAPER = {"A": 96.67, "B_no_transfer": 55.00, "B_10_clips": 81.67, "B_20_clips": 91.82}
# Our own goals for our pipeline (not the paper's): above the paper's every row, and near the
# ceiling once a few target clips are in.
TARGETS = {"A": 99.0, "B_no_transfer": 90.0, "B_10_clips": 97.0, "B_20_clips": 98.0}
ROW_NAMES = {"A": "(i) trained and tested on A", "B_no_transfer": "(ii) on all of B, no transfer"}
CURVE_NAMES = {"propnet": "propnet, pretrained on the fleet (ours)",
               "paper_cnn_from_A": "paper_cnn fine-tuned from A",
               "paper_cnn_scratch": "paper_cnn from scratch on the shots",
               "baseline": "shaft-order logistic regression (classical baseline)"}
SMALL_N = 20  # test sets below this many clips: one clip moves the figure 5 points or more


def write_report(exp: Experiment, summary: dict, seeds: list[dict], run_dir: Path) -> Path:
    figures = [plot_learning_curve(summary, run_dir / "learning_curve.png")]
    confusions = _confusion_figures(seeds[0], run_dir)
    sizes = row_test_sizes(exp, seeds[0].get("n_target"))
    one_seed = len(summary["seeds"]) == 1
    spread = ("One seed, so each figure is one run, with no spread." if one_seed else
              "Accuracy in %, mean +/- standard deviation over seeds (minimum in brackets).")
    lines = [f"# {exp.name}", "", exp.description.strip(), "",
             f"Seeds: {', '.join(map(str, summary['seeds']))}. {_wall_time(summary)} "
             f"Accuracy in %. {spread} "
             f"propnet is pretrained on the fleet once (seed {summary['seeds'][0]}); the seeds "
             "vary the splits, the fine-tuning and the training of paper_cnn.", "",
             "## The paper's protocol", "",
             "Each row names its test set and its size n (clips). The rows test on different "
             "clips, so they do not compare with each other or with the learning curve below "
             f"point for point; rows marked small rest on fewer than {SMALL_N} clips, where one "
             "clip moves the figure by 100/n points.", "",
             *paper_table(summary, sizes), "", *_paper_cnn_note(summary, sizes),
             *confusions,
             "## Learning curve on the target", "",
             "Test accuracy on a fixed held-out part of the target "
             f"({_size_text(sizes.get('curve'))}), against clips per class used for "
             "fine-tuning (K = 0: no target clip at all).", "",
             *curve_table(summary, exp.protocol.learning_curve), "",
             f"![learning curve]({figures[0].name})", ""]
    if summary.get("latency"):
        from diag.experiments.paper.latency_stage import latency_section
        lines += latency_section(summary["latency"], run_dir)
    lines += ["## Targets", "",
              "Our own goals for our pipeline (the paper sets none); the paper's figures are in "
              "the table above.", "", *target_lines(summary)]
    if summary.get("latency"):
        from diag.experiments.paper.latency_stage import latency_target_lines
        lines += latency_target_lines(summary["latency"])
    lines += [""]
    path = run_dir / "report.md"
    write_text(path, "\n".join(lines) + "\n")
    return path


def row_test_sizes(exp: Experiment, n_target: int | None) -> dict:
    """Clips in each row's test set, from the protocol (both classes, so twice per class)."""
    p = exp.protocol
    sizes = {"A": 2 * p.test_per_class}
    if n_target:
        sizes["B_no_transfer"] = n_target
        for k in p.shots:
            sizes[f"B_{2 * k}_clips"] = n_target - 2 * (k + p.target_val_per_class)
        sizes["curve"] = n_target - 2 * (max(p.learning_curve) + p.target_val_per_class)
    return sizes


TEST_SETS = {"A": "held-out clips of A", "B_no_transfer": "every clip of B"}


def paper_table(summary: dict, sizes: dict | None = None) -> list[str]:
    rows, sizes = summary["rows"], sizes or {}
    header = ["| row | test set | paper | paper_cnn (ours, reimplemented) | "
              "propnet pipeline (ours) |", "|---|---|---:|---:|---:|"]
    out = []
    for row in rows["propnet"]:
        name = (ROW_NAMES[row] if row in ROW_NAMES
                else f"fine-tuned on {row.split('_')[1]} clips of B")
        paper = PAPER.get(row)
        test_set = TEST_SETS.get(row, "the rest of B (less shots and validation)")
        out.append(f"| {name} | {test_set}, {_size_text(sizes.get(row))} | "
                   f"{'' if paper is None else f'{paper:.2f}'} | "
                   f"{_cell(rows['paper_cnn'].get(row))} | {_cell(rows['propnet'][row])} |")
    return header + out


def _size_text(n: int | None) -> str:
    if n is None:
        return "n unknown"
    return f"n = {n}" + (" (small)" if n < SMALL_N else "")


def _paper_cnn_note(summary: dict, sizes: dict) -> list[str]:
    """Say why paper_cnn falls behind where it does: a small budget, not a broken model."""
    ours = summary["rows"]["paper_cnn"]
    tuned = [r for r in ours if r.startswith("B_") and r != "B_no_transfer" and ours[r]]
    worse = [r for r, before in zip(tuned[1:], tuned) if ours[r]["mean"] < ours[before]["mean"]]
    a = ours.get("A")
    if not (worse or (a and a["mean"] < 0.8)):
        return []
    return ["paper_cnn learns from scratch (one convolution, one dense layer, no pretraining) "
            "within this experiment's epoch budget, and its fine-tuned rows start from that "
            "model with a new head on a few clips; with the quickstart's short budget and test "
            "sets of a handful of clips its figures move by whole clips and need not rise with "
            "more shots. The full-size run (diag run paper) gives it 160 clips of 6 s and more "
            "epochs.", ""]


def _wall_time(summary: dict) -> str:
    """This invocation's time, and the seeds' own work time kept from the run that did it."""
    seed_times = [t for t in summary.get("seed_wall_s", []) if t is not None]
    own = f"This run took {summary['wall_s']:.0f} s."
    if seed_times:
        own += (f" The seeds' own work took {', '.join(f'{t:.0f}' for t in seed_times)} s "
                "(timed when each was computed; a resumed run reuses them).")
    return own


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
        name = (ROW_NAMES[row] if row in ROW_NAMES
                else f"fine-tuned on {row.split('_')[1]} clips of B")
        out.append(f"- {name}: target {goal:.0f}%, got {got:.2f}%: {verdict}")
    curve = summary["learning_curve"]
    behind = [(k, name) for k, point in curve["propnet"].items() for name, other in curve.items()
              if name != "propnet" and other[k] and point and other[k]["mean"] > point["mean"]]
    out.append("- ours at or above every other method of the learning curve at every K: " + (
        "met" if not behind else "missed: " + ", ".join(
            f"the {CURVE_NAMES.get(n, n)} is ahead at K={k}" for k, n in behind)))
    return out


def _confusion_figures(seed: dict, run_dir: Path) -> list[str]:
    """Confusion matrices on B after the most shots, first seed, both pipelines."""
    from diag.core.evaluate import plot_confusion

    lines = []
    for pipeline, result in seed.get("confusion", {}).items():
        title = (f"{pipeline} fine-tuned on {result['shots']} clips per class of B, tested on "
                 f"the rest of B (seed {seed['seed']})")
        path = plot_confusion({**result, "title": title}, run_dir / f"confusion_{pipeline}.png")
        lines.append(f"![{pipeline} on B after {result['shots']} shots per class, seed "
                     f"{seed['seed']}]({path.name})")
    return [f"Confusion on B after the most shots (seed {seed['seed']}):", "",
            " ".join(lines), ""] if lines else []


def plot_learning_curve(summary: dict, path: Path) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.6), constrained_layout=True)
    styles = {"propnet": dict(lw=3, marker="o", zorder=5), "baseline": dict(ls="--", marker="s"),
              "paper_cnn_from_A": dict(marker="^"), "paper_cnn_scratch": dict(marker="v")}
    curves = summary["learning_curve"]
    # Methods often tie (100% at every K): a small sideways offset per method and hollow
    # markers keep every line and point visible where they overlap.
    offsets = {name: 0.12 * (i - (len(curves) - 1) / 2) for i, name in enumerate(curves)}
    for name, points in curves.items():
        ks = [int(k) for k, v in points.items() if v]
        means = [100 * points[str(k)]["mean"] for k in ks]
        stds = [100 * points[str(k)]["std"] for k in ks]
        ax.errorbar([k + offsets[name] for k in ks], means, yerr=stds, capsize=3, mfc="none",
                    ms=7, alpha=0.9, label=CURVE_NAMES.get(name, name),
                    **styles.get(name, dict(marker="o")))
    ax.set_xlabel("target clips per class (K; methods drawn slightly apart)")
    ax.set_ylabel("test accuracy on the target (%)")
    ax.set_ylim(40, 101)
    ax.grid(alpha=0.3)
    config = summary.get("config", {})
    target = Path(str(config.get("target", "the target"))).stem
    n_seeds = len(summary.get("seeds", []))
    ax.set_title(f"Learning curve on {target}: {n_seeds} seed{'s' if n_seeds != 1 else ''}, "
                 f"fixed held-out test set", fontsize=10)
    # Below the axes, so the legend never hides a point.
    fig.legend(*ax.get_legend_handles_labels(), fontsize=8, loc="outside lower center", ncol=2)
    write_figure(fig, path, dpi=90)
    plt.close(fig)
    return path


def _cell(stats) -> str:
    if not stats:
        return "n/a"
    if stats.get("n", 2) == 1:
        return f"{100 * stats['mean']:.2f}, one seed"
    return f"{100 * stats['mean']:.2f} +/- {100 * stats['std']:.2f} ({100 * stats['min']:.1f})"
