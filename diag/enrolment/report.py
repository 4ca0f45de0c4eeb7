"""The enrolment report a drone owner reads: ``MODEL.enrolment.md`` and its figure beside it.

Every figure in it comes from held-out windows: each scored by a fit (the Gaussian and the
stand-in head) without its fold. The stand-ins are propsim's damage injected into this
drone's own windows, so their detection rate says how this detector hears faults of propsim's
kind in this drone's noise, not how it will hear a real break; the report says so.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from sklearn.metrics import roc_auc_score, roc_curve

from diag.enrolment.alarm import MARGIN
from diag.enrolment.gaussian import one_flight
from diag.enrolment.stand_ins import KINDS
from propsim.io.files import write_figure, write_text

TABLE_ROWS = 12  # recordings listed one by one; the rest in one row
SIGNATURE_BANDS = ((-np.inf, -10.0), (-10.0, 0.0), (0.0, np.inf))  # dB of the fault re the clip


def report_paths(model_path: str | Path) -> tuple[Path, Path]:
    model_path = Path(model_path)
    return (model_path.with_name(model_path.stem + ".enrolment.md"),
            model_path.with_name(model_path.stem + ".enrolment.png"))


def write_report(summary: dict, model_path: str | Path) -> Path:
    text_path, figure_path = report_paths(model_path)
    plot_scores(summary, figure_path)
    write_text(text_path, "\n".join(report_lines(summary, model_path, figure_path.name)) + "\n")
    return text_path


def report_lines(summary: dict, model_path, figure_name: str) -> list[str]:
    cfg, t = summary["config"], summary["threshold"]
    held, noisy = np.asarray(summary["held_out"]), np.asarray(summary["held_out_noisy"])
    enrolled_s = sum(r["heard_s"] for r in summary["recordings"])
    lines = [f"# Enrolment of {Path(model_path).name}", "",
             f"{enrolled_s:.1f} s of healthy flight with a rotor heard, in "
             f"{len(summary['recordings'])} recording(s), cut into {summary['windows']} windows "
             f"of {summary['window_s']:g} s; each window also enrolled with `{cfg['noise']}` "
             f"noise mixed in at {cfg['noise_snr_db'][0]:g} to {cfg['noise_snr_db'][1]:g} dB. "
             f"Embeddings by `{summary['trunk']}`.", ""]
    if summary["caution"]:
        lines += [f"**Caution:** {summary['caution']}.", ""]
    lines += ["| recording | seconds | rotor heard, s | flights | windows | left out (no rotor) "
              "| blade-pass tone, Hz |", "|---|---:|---:|---:|---:|---:|---:|"]
    shown = summary["recordings"][:TABLE_ROWS]
    lines += [f"| {Path(r['path']).name} | {r['seconds']:.1f} | {r['heard_s']:.1f} | "
              f"{r['flights']} | {r['windows']} | {r['unheard_windows']} | "
              f"{'-' if r['bpf_hz'] is None else format(r['bpf_hz'], '.0f')} |" for r in shown]
    rest = summary["recordings"][TABLE_ROWS:]
    if rest:
        lines.append(f"| and {len(rest)} more | {sum(r['seconds'] for r in rest):.1f} | "
                     f"{sum(r['heard_s'] for r in rest):.1f} | "
                     f"{sum(r['flights'] for r in rest)} | {sum(r['windows'] for r in rest)} | "
                     f"{sum(r['unheard_windows'] for r in rest)} | |")
    lines += ["", "## The threshold", "",
              f"Set for {100 * cfg['false_alarm_rate']:g}% false alarms on held-out healthy "
              f"windows ({summary['folds']} folds: "
              f"{'stretches of time' if one_flight(summary['flights']) else 'whole recordings'}"
              f", each judged by a fit without it): score {t:.2f}, above which a window reads "
              f"as faulty (P(faulty) 0.5). A window's score is the sum of three measures, each "
              f"in units of this drone's own healthy spread: how far its sound sits from the "
              f"enrolled sound (Mahalanobis distance of its embedding; left out with one "
              f"flight), how much more like damage the fleet model finds it than this "
              f"drone's healthy windows, and how far it has moved the way the faulty stand-ins "
              f"below move this drone's sound.", "",
              f"- held-out healthy windows above it: {100 * np.mean(held > t):.1f}%;",
              f"- the same windows with noise mixed in: {100 * np.mean(noisy > t):.1f}%.", "",
              "A later flight in another place, at another distance or in other noise can sit "
              "further from these recordings than they sit from each other: enrol on flights "
              "of several days and places where you can.", "",
              f"The streaming alarm (`{summary['alarm']['rule']}`, threshold "
              f"{summary['alarm']['threshold']:.3g}, drift {summary['alarm']['drift']:g}; in the "
              f"model's detector.json) is {MARGIN:g} times the highest CUSUM statistic the "
              f"held-out healthy streams reached ({summary['alarm']['healthy_peak']:.2f}), and "
              f"never under the rule's default: a margin over what was heard, not a measured "
              f"rate of false alarms per hour.", ""]
    lines += stand_in_lines(summary)
    lines += ["", f"![held-out scores]({figure_name})", ""]
    return lines


def stand_in_lines(summary: dict) -> list[str]:
    s = summary["stand_ins"]
    scores, kinds = np.asarray(s["score"]), np.asarray(s["kind"])
    signature, held = np.asarray(s["signature_db"]), np.asarray(summary["held_out"])
    t = summary["threshold"]
    lines = ["## Faulty stand-ins", "",
             "propsim's damage injected into this drone's windows at the rpm heard in them: the "
             "reference paper's broken blades (prop_a: 10 in cut to 8.6 in; prop_b: to 9.6 in) "
             "and a chipped tip, a bent blade, an added mass and a cracked blade at drawn "
             "severities. Those louder than the drone at its orders teach the detector "
             "which way damage moves this drone's sound, and all, each judged by a fit without "
             "its fold, measure which faults of propsim's kind this drone's noise hides, not "
             "how a real break will sound. "
             f"Windows with no blade-pass tone to put a fault at: {s['not_made']}.", ""]
    if not len(scores):
        return lines + ["No stand-in could be made.", ""]
    lines += ["| stand-ins | made | detected at the threshold | ROC-AUC against held-out "
              "healthy |", "|---|---:|---:|---:|"]
    rows = [(kind, kinds == kind) for kind in KINDS]
    rows += [(_band_name(lo, hi), (signature >= lo) & (signature < hi))
             for lo, hi in SIGNATURE_BANDS]
    for name, chosen in rows:
        if not np.any(chosen):
            lines.append(f"| {name} | 0 | - | - |")
            continue
        caught = 100 * np.mean(scores[chosen] > t)
        lines.append(f"| {name} | {int(chosen.sum())} | {caught:.1f}% | "
                     f"{auc(held, scores[chosen]):.3f} |")
    quiet = int(np.sum(signature < 0))
    lines += ["", f"{quiet} of {len(signature)} stand-ins are quieter than the drone's own sound "
              f"at their shaft orders (signature under 0 dB): those are the faults this drone's "
              f"noise can hide.", ""]
    return lines


def auc(healthy, faulty) -> float:
    labels = np.r_[np.zeros(len(healthy)), np.ones(len(faulty))]
    return float(roc_auc_score(labels, np.r_[healthy, faulty]))


def plot_scores(summary: dict, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt


    held, noisy = np.asarray(summary["held_out"]), np.asarray(summary["held_out_noisy"])
    faulty = np.asarray(summary["stand_ins"]["score"])
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 3.8))
    top = np.quantile(np.r_[held, noisy, faulty], 0.99) if len(faulty) else held.max()
    bottom = min(np.quantile(held, 0.01), 0.0)
    bins = np.linspace(bottom, top * 1.05 if top > 0 else 1.0, 40)
    for values, label in ((held, "held-out healthy"), (noisy, "healthy + noise"),
                          (faulty, "faulty stand-ins")):
        if len(values):
            left.hist(np.clip(values, bins[0], bins[-1]), bins, histtype="step", density=True,
                      label=label)
    left.axvline(summary["threshold"], color="k", linestyle="--", label="threshold")
    left.set(xlabel="score against the enrolled sound", ylabel="density")
    left.legend(fontsize=8)
    if len(faulty):
        fpr, tpr, _ = roc_curve(np.r_[np.zeros(len(held)), np.ones(len(faulty))],
                                np.r_[held, faulty])
        right.plot(fpr, tpr, label=f"stand-ins, AUC {auc(held, faulty):.3f}")
    right.plot([0, 1], [0, 1], color="0.7", linestyle=":")
    right.set(xlabel="false-alarm rate (held-out healthy)", ylabel="stand-ins detected")
    right.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    write_figure(fig, path, dpi=120)
    plt.close(fig)
    return path


def _band_name(lo: float, hi: float) -> str:
    if np.isinf(lo):
        return f"signature under {hi:g} dB"
    if np.isinf(hi):
        return f"signature {lo:g} dB and above"
    return f"signature {lo:g} to {hi:g} dB"
