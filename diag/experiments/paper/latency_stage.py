"""The online-detection stage of `diag run` and its part of the report.

``latency_stage`` runs ``measure_latency`` on the experiment's target airframe with our pipeline
fine-tuned on ``latency.shots`` clips per class (first seed), optionally fine-tuned further on
stream windows of the target's twin (``latency.stream_clips_per_class``), writes the operating
curve into the run folder and returns a JSON-able summary; ``latency_section`` turns it into
markdown.
"""

from __future__ import annotations

from pathlib import Path

from diag.experiments.common import tuned_model_name
from diag.online.detector_file import write_detector_file
from diag.online.latency import TARGETS, measure_latency, meets_targets, plot_operating_curve
from propsim.io.errors import UserError

PLOT = "latency_operating_curve.png"
STREAM_SEED = 7  # root seed of the stream windows (plus the protocol seed)
ROWS = (("median_delay_s", "median delay, s", "{:.2f}"), ("p95_delay_s", "p95 delay, s", "{:.2f}"),
        ("max_delay_s", "max delay, s", "{:.2f}"), ("missed_rate", "missed", "{:.1%}"),
        ("false_alarms_per_hour", "false alarms per hour", "{:.2f}"),
        ("false_alarms_per_hour_upper95", "false alarms per hour, 95% upper bound", "{:.2f}"))
TARGET_TEXT = {"median_delay_s": "median delay <= 0.5 s", "p95_delay_s": "p95 delay <= 1.5 s",
               "missed_rate": "missed <= 1%", "false_alarms_per_hour": "<= 1 false alarm per hour"}


def latency_stage(exp, data, run_dir: Path, progress=None) -> dict:
    """Measure detection latency on ``exp.target``; the PNG goes to ``run_dir / PLOT``."""
    run_dir = Path(run_dir)
    seed = exp.protocol.seeds[0]
    model = run_dir / "models" / f"seed{seed}" / tuned_model_name("propnet", exp.latency.shots)
    if not model.is_file():
        raise UserError(f"latency: no model {model}; the latency stage runs propnet fine-tuned on "
                        f"{exp.latency.shots} clips per class, so add {exp.latency.shots} to "
                        f"protocol.shots (or set latency.shots to one of "
                        f"{list(exp.protocol.shots)})")
    # stream_clips_per_class > 0 first fine-tunes that model further on detector windows of
    # the target's twin (diag/online/stream_windows.py); every_n_hops > 1 runs the model less often.
    clips = exp.latency.stream_clips_per_class
    if clips:
        from diag.online.stream_windows import finetune_stream

        tuned = model.with_name(f"{model.stem}_stream.pt")
        if not tuned.is_file():
            finetune_stream(model, exp.target, tuned,
                            run_dir / "data" / f"stream_{Path(exp.target).stem}_seed{seed}", clips,
                            val_per_class=max(1, clips // 10), seed=STREAM_SEED + seed,
                            progress=progress)
        model = tuned
    result = measure_latency(model, [exp.target], exp.latency.episodes, seed=seed,
                             flight_s=exp.latency.flight_s, progress=progress,
                             every_n_hops=exp.latency.every_n_hops)
    result["model"] = str(model)
    result["detector_file"] = str(write_detector_file(model, result))  # watch reads it
    result["plot"] = str(plot_operating_curve(result, run_dir / PLOT))
    result.pop("flights")  # per-flight detail: too long for metrics.json
    return result


def latency_section(latency: dict, run_dir: Path) -> list[str]:
    """Markdown: ours against the paper-style baseline, the targets, and the operating curve."""
    base = latency["baseline"]
    rule = (f"CUSUM on the log-odds, drift {latency['drift']:g}, "
            f"threshold {latency['threshold']:.3g}"
            if latency["rule"] == "cusum" else
            f"{latency['k']} of the last {latency['n']} hops with P(faulty) >= "
            f"{latency['threshold']:.3g}")
    lines = ["## Online detection", "",
             f"{latency['episodes']} seeded flights of {latency['flight_s']:g} s on "
             f"{', '.join(Path(a).stem for a in latency['airframes'])} "
             f"(seeds {latency['seed']} on), "
             f"half with a propeller breaking; {latency['faulty_flights']} broke. Our detector: "
             f"{latency['model_name']} on a sliding {latency['window_s']:.2f} s window every "
             f"{latency['hop_s']:g} s, {rule}. {_sentence(latency['calibration']['note'])} "
             f"False alarms are counted over {latency['healthy_hours']:.2f} h of healthy flight "
             f"(healthy flights and faulty ones before the break), so "
             f"{latency['false_alarms']} false alarm(s) there allow "
             f"up to {_fmt(latency['false_alarms_per_hour_upper95'], '{:.1f}')} per hour at 95% "
             f"confidence.", "",
             "| | streaming detector (ours) | paper-style 6 s clips | target |",
             "|---|---:|---:|---:|"]
    limits = {**TARGETS, "max_delay_s": None, "false_alarms_per_hour_upper95": None}
    for key, name, fmt in ROWS:
        target = limits[key]
        lines.append(f"| {name} | {_fmt(latency.get(key), fmt)} | {_fmt(base.get(key), fmt)} | "
                     f"{'' if target is None else fmt.format(target)} |")
    lines += ["", "Targets (streaming detector):", ""]
    for key, met in meets_targets(latency).items():
        verdict = "no data" if met is None else "met" if met else "missed"
        lines.append(f"- {TARGET_TEXT[key]}: {verdict}{_by(latency, key, met)}")
    return lines + ["", f"![operating curve]({Path(latency.get('plot', PLOT)).name})", ""]


def _by(latency: dict, key: str, met) -> str:
    if met is None or met:
        return ""
    value, limit = latency[key], TARGETS[key]
    return f" ({value:.3g} against {limit:g}, {value / limit:.1f}x the limit)"


def _sentence(text: str) -> str:
    return text[:1].upper() + text[1:] + "."


def _fmt(value, fmt: str) -> str:
    return "n/a" if value is None else fmt.format(value)
