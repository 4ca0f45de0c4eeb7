"""The figures of ``diag latency``: the operating curve of the threshold sweep, and each
break's delay against its severity."""

from __future__ import annotations

from pathlib import Path

from diag.online.latency_metrics import TARGETS
from propsim.io.files import write_figure


def plot_operating_curve(result: dict, path: Path) -> Path:
    """Left: median and p95 delay against false alarms per hour, one point per threshold (the
    operating curve). Right: both against the threshold itself, which stays readable when few
    or no false alarms happen. The chosen threshold and the 6 s baseline are marked."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import ScalarFormatter

    path.parent.mkdir(parents=True, exist_ok=True)
    rows = [r for r in result["sweep"] if r["median_delay_s"] is not None]
    fig, (curve, sweep) = plt.subplots(1, 2, figsize=(11, 4.2))
    if not rows:  # no true alarm at any threshold: no delay to draw
        fig.text(0.5, 0.5, "no true alarm at any threshold", ha="center")
        write_figure(fig, path, dpi=110)
        plt.close(fig)
        return path
    fa = [r["false_alarms_per_hour"] for r in rows]
    thr = [r["threshold"] for r in rows]
    for ax, x in ((curve, fa), (sweep, thr)):
        ax.plot(x, [r["median_delay_s"] for r in rows], "o-", ms=3, label="median delay")
        ax.plot(x, [r["p95_delay_s"] for r in rows], "s--", ms=3, alpha=0.6, label="p95 delay")
        ax.axhline(TARGETS["median_delay_s"], color="grey", lw=0.8, ls=":")
        ax.set_yscale("log")
        ax.yaxis.set_major_formatter(ScalarFormatter())
        ax.yaxis.set_minor_formatter(ScalarFormatter())
        ax.set_ylabel("detection delay, s")
    if result["median_delay_s"] is not None:
        for ax, x in ((curve, result["false_alarms_per_hour"]), (sweep, result["threshold"])):
            ax.plot(x, result["median_delay_s"], "o", ms=12, mfc="none", mec="red", mew=2,
                    label=f"chosen threshold {result['threshold']:.3g}")
    base = result["baseline"]
    if base["median_delay_s"] is not None:
        curve.plot(base["false_alarms_per_hour"], base["median_delay_s"], "*", ms=14, color="black",
                   label=f"paper-style {base['clip_s']:g} s clips")
    curve.axvline(result["calibration"]["target_false_alarms_per_hour"], color="grey", lw=0.8,
                  ls=":")
    curve.set_xlabel(f"false alarms per hour of healthy flight ({result['healthy_hours']:.2f} h)")
    curve.set_title(f"operating curve: {result['model_name']}, {result['rule']}, "
                    f"{result['episodes']} flights", fontsize=10)
    curve.legend(fontsize=8, loc="best", framealpha=0.8)
    sweep.set_xscale("log")
    sweep.set_xlabel(f"{result['rule']} threshold")
    alarms = sweep.twinx()
    alarms.plot(thr, fa, "-", color="tab:red", lw=1, label="false alarms / h (reported)")
    alarms.plot(thr, [r["calibration_false_alarms_per_hour"] for r in rows], ":", color="tab:red",
                label="false alarms / h (calibration)")
    alarms.set_ylabel("false alarms per hour", color="tab:red")
    alarms.set_ylim(bottom=0, top=max([1.0, *fa]) * 1.1)
    # One legend for both axes of the sweep, below it, so the two never overlap each other or
    # the curves.
    handles = [h for a in (sweep, alarms) for h in a.get_legend_handles_labels()[0]]
    labels = [t for a in (sweep, alarms) for t in a.get_legend_handles_labels()[1]]
    sweep.legend(handles, labels, fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.18),
                 ncol=2)
    sweep.set_title("the sweep against the threshold", fontsize=10)
    fig.text(0.01, 0.01, "Delays count detected flights only: a threshold that misses more "
             "flights can show a shorter median delay.", fontsize=8, style="italic")
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    write_figure(fig, path, dpi=110)
    plt.close(fig)
    return path


def plot_delay_by_severity(flights: list, alarms: list, path: Path) -> Path:
    """Each faulty flight's delay against its severity (the share of the diameter the break
    took off), one colour per kind of damage; misses drawn at the top as crosses."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path.parent.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(6, 4))
    faulty = [(f, a) for f, a in zip(flights, alarms) if f["onset_s"] is not None]
    delays = [a - f["onset_s"] for f, a in faulty if a is not None and a > f["onset_s"]]
    top = max([1.0, *delays]) * 1.15
    for name in sorted({f["condition"] for f, _ in faulty}):
        rows = [(f, a) for f, a in faulty if f["condition"] == name]
        heard = [(f["severity"], a - f["onset_s"]) for f, a in rows
                 if a is not None and a > f["onset_s"]]
        lost = [f["severity"] for f, a in rows if a is None or a <= f["onset_s"]]
        dots = ax.plot(*zip(*heard), "o", ms=4, alpha=0.6, label=name) if heard else None
        if lost:
            ax.plot(lost, [top] * len(lost), "x", color=dots[0].get_color() if dots else None,
                    label=f"{name}: missed or alarmed early")
    ax.set_xlabel("severity: share of the diameter broken off")
    ax.set_ylabel("detection delay, s")
    ax.set_title(f"delay against severity, {len(faulty)} breaks", fontsize=10)
    if faulty:
        ax.legend(fontsize=8)
    fig.tight_layout()
    write_figure(fig, path, dpi=110)
    plt.close(fig)
    return path
