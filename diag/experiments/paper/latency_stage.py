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
from diag.online.latency import measure_latency
from diag.online.latency_metrics import TARGETS, meets_targets
from diag.online.latency_plots import plot_operating_curve
from propsim.io.errors import UserError

PLOT = "latency_operating_curve.png"
STREAM_SEED = 7  # root seed of the stream windows (plus the protocol seed)
ROWS = (("median_delay_s", "median delay, s", "{:.2f}"), ("p95_delay_s", "p95 delay, s", "{:.2f}"),
        ("max_delay_s", "max delay, s", "{:.2f}"), ("missed_rate", "missed", "{:.1%}"),
        ("false_alarms_per_hour", "false alarms per hour", "{:.2f}"),
        ("false_alarms_per_hour_upper95", "false alarms per hour, 95% upper bound", "{:.2f}"))
TARGET_TEXT = {
    "median_delay_s": f"median delay <= {TARGETS['median_delay_s']:g} s",
    "p95_delay_s": f"p95 delay <= {TARGETS['p95_delay_s']:g} s",
    "missed_rate": f"missed <= {TARGETS['missed_rate']:.0%}",
    "false_alarms_per_hour": f"<= {TARGETS['false_alarms_per_hour']:g} false alarms per hour",
    "false_alarms_per_hour_upper95": ("95% upper bound of the false alarms <= "
                                      f"{TARGETS['false_alarms_per_hour_upper95']:g} per hour")}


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
                             every_n_hops=exp.latency.every_n_hops,
                             criterion=exp.latency.calibrate_by)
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
    measured = _rate_measured(latency)
    lines = ["## Online detection", "",
             f"{latency['episodes']} seeded flights of {latency['flight_s']:g} s on "
             f"{', '.join(Path(a).stem for a in latency['airframes'])} "
             f"(seeds {latency['seed']} on), each with an even chance of a propeller breaking "
             f"at a random moment; in {latency['faulty_flights']} of them one broke. Our "
             f"detector: {latency['model_name']} on a sliding {_window(latency['window_s'])} "
             f"every {latency['hop_s']:g} s, {rule}. "
             f"{_sentence(latency['calibration']['note'])} {_cliff(latency)}"
             f"False alarms are counted over {latency['healthy_hours']:.2f} h of healthy flight "
             f"(healthy flights and faulty ones before the break)" + (
                 f", so {latency['false_alarms']} false alarm(s) there allow up to "
                 f"{_fmt(latency['false_alarms_per_hour_upper95'], '{:.1f}')} per hour at 95% "
                 f"confidence." if measured else
                 f": too little to support a rate per hour (at least {MIN_HEALTHY_HOURS:g} h "
                 f"is needed), so the false-alarm rate is not measured here; "
                 f"{latency['false_alarms']} false alarm(s) happened."), "",
             "| | streaming detector (ours) | paper-style 6 s clips | target |",
             "|---|---:|---:|---:|"]
    limits = {**TARGETS, "max_delay_s": None}
    for key, name, fmt in ROWS:
        target = limits[key]
        if key.startswith("false_alarms_per_hour") and not measured:
            ours = theirs = "not measured"
        else:
            ours, theirs = _fmt(latency.get(key), fmt), _fmt(base.get(key), fmt)
        lines.append(f"| {name} | {ours} | {theirs} | "
                     f"{'' if target is None else fmt.format(target)} |")
    return lines + ["", f"![operating curve]({Path(latency.get('plot', PLOT)).name})", ""]


MIN_HEALTHY_HOURS = 1.0  # below this, a rate per hour rests on too little flight to be judged


def latency_target_lines(latency: dict) -> list[str]:
    """The online targets (our own goals) and their verdicts, for the report's Targets list."""
    lines = []
    for key, met in meets_targets(latency).items():
        if key.startswith("false_alarms_per_hour") and not _rate_measured(latency):
            verdict = (f"not measured ({latency['healthy_hours']:.2f} h of healthy flight, "
                       f"under {MIN_HEALTHY_HOURS:g} h)")
        else:
            verdict = ("no data" if met is None else "met" if met else "missed"
                       ) + _by(latency, key, met)
        lines.append(f"- online detection, {TARGET_TEXT[key]}: {verdict}")
    return lines


def _rate_measured(latency: dict) -> bool:
    return latency["healthy_hours"] >= MIN_HEALTHY_HOURS


def _window(window_s: float) -> str:
    nominal = round(window_s, 1)
    if abs(window_s - nominal) < 0.005:
        return f"{window_s:.2f} s window"
    return (f"{window_s:.2f} s window (the whole STFT frames that fit in {nominal:g} s, a "
            f"little {'under' if window_s < nominal else 'over'} it)")


def _cliff(latency: dict) -> str:
    """A sentence when the next more sensitive threshold of the sweep false-alarms far more."""
    sweep = sorted(latency.get("sweep", []), key=lambda r: r["threshold"])
    chosen = [i for i, r in enumerate(sweep) if r["threshold"] == latency["threshold"]]
    if not chosen or chosen[0] == 0 or not latency["calibration"]["target_reached"]:
        return ""
    here, before = sweep[chosen[0]], sweep[chosen[0] - 1]
    rate, target = (before["calibration_false_alarms_per_hour"] or 0.0,
                    latency["calibration"]["target_false_alarms_per_hour"])
    if rate < 3 * max(target, here["calibration_false_alarms_per_hour"] or 0.0):
        return ""
    return (f"The chosen threshold sits at a cliff of the calibration curve: the next more "
            f"sensitive one of the sweep ({before['threshold']:.3g}) gives {rate:.1f} false "
            f"alarms per hour on the calibration flights, so a slightly different flight mix "
            f"could move the rate a lot. ")


def _by(latency: dict, key: str, met) -> str:
    if met is None or met:
        return ""
    value, limit = latency[key], TARGETS[key]
    over = value / limit - 1
    amount = f"{over:.0%} over" if over < 1 else f"{value / limit:.1f} times"
    return f" ({value:.3g} against {limit:g}, {amount} the limit)"


def _sentence(text: str) -> str:
    return text[:1].upper() + text[1:] + "."


def _fmt(value, fmt: str) -> str:
    return "n/a" if value is None else fmt.format(value)
