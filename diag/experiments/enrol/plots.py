"""runs/<name>/report.png of an enrolment benchmark: ROC-AUC of every detector on every drone
set, at each enrolment amount, the seeds' range as a bar (``run.summarise``'s table)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from propsim.io.files import write_figure

FIGURES = (("auc_audible", "ROC-AUC, audible faults (SNR >= 0 dB)"),
           ("auc_pooled", "ROC-AUC, every fault and SNR band"))


def plot_enrol(summary: dict, names: dict, path: Path) -> Path:
    """One row of panels per figure, one panel per drone set; chance (0.5) drawn."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sets = list(summary["table"])
    fig, axes = plt.subplots(len(FIGURES), len(sets), figsize=(4.2 * len(sets), 6.5),
                             squeeze=False, sharey=True)
    for row, (key, label) in enumerate(FIGURES):
        for column, name in enumerate(sets):
            _panel(axes[row][column], summary["table"][name], key, names)
            axes[row][column].set_title(f"{name}: {label}" if row == 0 else label, fontsize=8)
    shown: dict = {}  # one legend under the panels, every method of any panel, none hidden
    for ax in axes.flat:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            shown.setdefault(label, handle)
    rows = -(-len(shown) // 5)
    fig.legend(list(shown.values()), list(shown), fontsize=7, loc="lower center", ncol=5,
               frameon=False)
    fig.tight_layout(rect=(0, 0.035 * rows, 1, 1))
    write_figure(fig, path, dpi=110)
    plt.close(fig)
    return path


def _panel(ax, table: dict, key: str, names: dict) -> None:
    amounts = list(table)
    methods = [m for m in names if any(m in table[a] for a in amounts)]
    width = 0.8 / len(methods)
    for i, method in enumerate(methods):
        stats = [table[a].get(method, {}).get(key) for a in amounts]
        mean = np.array([np.nan if s is None else s["mean"] for s in stats])
        low = np.array([np.nan if s is None else s["mean"] - s["min"] for s in stats])
        high = np.array([np.nan if s is None else s["max"] - s["mean"] for s in stats])
        ax.bar(np.arange(len(amounts)) + (i - (len(methods) - 1) / 2) * width, mean, width,
               yerr=[low, high], capsize=2, label=names[method])
    ax.axhline(0.5, color="grey", lw=0.8, ls=":")
    ax.set_xticks(range(len(amounts)), [f"{a} s" for a in amounts])
    ax.set_ylim(0.3, 1.0)
