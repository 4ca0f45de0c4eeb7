"""``diag run enrol``: every drone enrolled on its own healthy audio, judged on other flights or
recordings of it, with the baselines beside it (``methods.py``), on ICSV31's and DCASE's terms
(``metrics.py``).

Per seed and drone: the enrolment audio for the largest amount is made (synthetic flights) or
drawn (a real drone's recordings, split by source recording), each smaller amount is a prefix
of it, so the amounts are nested; the judged clips are made once and heard raw and through
the test noise bank at every SNR band. Each (seed, drone) is saved when done and skipped by a
rerun, so an interrupted run loses one drone at most.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from diag.core.data import file_digest
from diag.core.model_file import load_model
from diag.core.shipped_model import shipped_model_path
from diag.experiments.common import cached_seed, mean_defined, say, seed_stats, settings_key
from diag.experiments.config import EXPERIMENTS
from diag.experiments.enrol.config import (
    OPTIONAL_BASELINES,
    SNR_BANDS,
    EnrolExperiment,
    load_enrol_experiment,
)
from diag.experiments.enrol.drones import (
    hear_through_noise,
    real_drone,
    synthetic_drone,
    synthetic_drones,
    write_enrolment,
)
from diag.experiments.enrol.methods import LEFT_OUT, METHODS, THRESHOLDED, fit_methods
from diag.experiments.enrol.metrics import drone_figures, left_out_figures
from propsim.datasets.noise_bank import load_noise_bank
from propsim.io.files import write_json
from propsim.io.lock import exclusive_lock
from propsim.physics.noise_mix import realdata_root

ENROL_YAML = EXPERIMENTS / "enrol.yaml"


def run_enrol(path: str | Path = ENROL_YAML, recordings: str | Path | None = None,
              progress: bool | None = None) -> Path:
    exp = load_enrol_experiment(path)
    started = time.perf_counter()
    trunk_file = exp.trunk or shipped_model_path()
    trunk = load_model(trunk_file)
    bank = load_noise_bank(exp.test_noise)
    enrol_noise = "real" if realdata_root() else "synthetic"
    root = exp.recordings_root(recordings)
    run_dir = Path(exp.runs_dir) / exp.name
    (run_dir / "seeds").mkdir(parents=True, exist_ok=True)
    key = drone_key(exp, file_digest(Path(trunk_file)), bank.describe(), root)
    with exclusive_lock(run_dir, str(run_dir)):  # one writer per run folder
        results = []
        for seed in exp.seeds:
            for name, make in _drones(exp, root, seed):
                results.append(cached_seed(
                    exp.name, seed, run_dir, key, f"enrolling {name}", part=name,
                    compute=lambda make=make, seed=seed: judge_drone(exp, make, trunk, bank,
                                                                     enrol_noise, seed)))
        summary = summarise(exp, results, time.perf_counter() - started, bank, root)
        write_json(run_dir / "metrics.json", summary)
        from diag.experiments.enrol.report import write_enrol_report
        write_enrol_report(exp, summary, run_dir)
        say(f"{exp.name}: done in {summary['wall_s']:.0f} s")
    return run_dir


def drone_key(exp: EnrolExperiment, trunk_digest: str, bank: str, root: Path) -> str:
    """What shapes one drone's saved figures, the methods compared among them: not the seeds,
    the number of airframes or the list of real drones (airframe i and a drone's split are the
    same whatever the others), so a run given more seeds or drones keeps every drone it has
    done."""
    settings = exp.to_dict()
    for name in ("name", "description", "seeds", "workers", "data_dir", "runs_dir",
                 "source_file"):
        settings.pop(name)
    settings["synthetic"].pop("airframes")
    settings["real"].pop("drones")
    if "five_commands" not in exp.baselines:  # its epochs shape nothing then
        settings.pop("five_commands_epochs")
    return settings_key({**settings, "trunk": trunk_digest, "bank": bank,
                         "recordings": str(root), "methods": list(methods_of(exp))})


def methods_of(exp: EnrolExperiment) -> tuple[str, ...]:
    """The methods the benchmark compares: every one, less the optional baselines not asked."""
    return tuple(m for m in METHODS if m not in OPTIONAL_BASELINES or m in exp.baselines)


def _drones(exp: EnrolExperiment, root: Path, seed: int) -> list:
    """(name, a function of the amount of enrolment audio that makes the drone) of every
    drone of the benchmark; real drones whose recordings are not there are left out."""
    most = max(exp.enrol_seconds)
    out = [(frame.name, lambda frame=frame, s=flights: synthetic_drone(frame, s, exp.synthetic,
                                                                      most))
           for frame, flights in synthetic_drones(exp.synthetic, seed)]
    for drone in exp.real.drones:
        if not (root / drone.folder).is_dir():
            say(f"{exp.name}: {drone.folder}: not at {root}, left out")
            continue
        out.append((Path(drone.folder).name,
                    lambda d=drone: real_drone(root, d, exp.real, seed, most)))
    return out


def judge_drone(exp: EnrolExperiment, make, trunk, bank, enrol_noise: str, seed: int) -> dict:
    """Every method at every enrolment amount on one drone: its figures and what it heard."""
    drone = make()
    hear_through_noise(drone.judged, bank, SNR_BANDS, seed)
    out = {"drone": drone.name, "synthetic": drone.synthetic, "blades": drone.blades,
           "note": drone.note, "amounts": {}}
    with tempfile.TemporaryDirectory() as tmp:
        for seconds in sorted(exp.enrol_seconds):
            paths = write_enrolment(drone, seconds, Path(tmp) / f"{seconds:g}s")
            audio = drone.enrol_audio[:len(paths)]
            judge, enrolled = fit_methods(
                paths, audio, drone.blades, trunk, exp.false_alarms, enrol_noise, seed,
                drone.labelled_faults,
                exp.five_commands_epochs if "five_commands" in exp.baselines else None,
                None if drone.ceiling_healthy is None else drone.ceiling_healthy(seconds))
            scores = {band: {part: judge(clips) for part, clips in heard.items()}
                      for band, heard in drone.judged.bands.items()}
            out["amounts"][f"{seconds:g}"] = {
                "enrolled_s": enrolled["enrolled_s"],
                "methods": {m: drone_figures(_by_band(scores, lambda s, m=m: s[m]), drone.judged,
                                             m in THRESHOLDED)
                            for m in METHODS if m in scores["raw"]["healthy"]},
                LEFT_OUT: left_out_figures(
                    {kind: _by_band(scores, lambda s, k=kind: s[LEFT_OUT][k])
                     for kind in scores["raw"]["healthy"][LEFT_OUT]}, drone.judged)}
    return out


def _by_band(scores: dict, pick) -> dict:
    """band -> {part: one method's scores}, ``pick`` choosing them from the judge's dict."""
    return {band: {part: pick(by_method) for part, by_method in parts.items()}
            for band, parts in scores.items()}


def summarise(exp: EnrolExperiment, results: list, wall_s: float, bank, root: Path) -> dict:
    """Figures by drone set (synthetic, or each real drone), amount and method: per seed the
    mean over the set's drones, then statistics over seeds."""
    sets: dict = {}
    for r in results:
        sets.setdefault("synthetic" if r["synthetic"] else r["drone"], []).append(r)
    table = {name: {amount: {m: _over_seeds(rows, lambda r, a=amount, m=m:
                                            r["amounts"][a]["methods"][m])
                             for m in METHODS if m in rows[0]["amounts"][amount]["methods"]}
                    for amount in rows[0]["amounts"]}
             for name, rows in sets.items()}
    left_out = {name: {amount: _over_seeds(rows, lambda r, a=amount: r["amounts"][a][LEFT_OUT])
                       for amount in rows[0]["amounts"]}
                for name, rows in sets.items()}
    return {"experiment": exp.to_dict(), "seeds": list(exp.seeds), "table": table,
            LEFT_OUT: left_out,
            "drones": {name: sorted({r["drone"] for r in rows}) for name, rows in sets.items()},
            "enrolled_s": {name: {a: seed_stats([r["amounts"][a]["enrolled_s"] for r in rows])
                                  for a in rows[0]["amounts"]} for name, rows in sets.items()},
            "notes": {name: rows[0]["note"] for name, rows in sets.items()},
            "test_noise": bank.describe(), "recordings": str(root),
            "wall_s": round(wall_s, 1)}


def _over_seeds(rows: list, figures_of) -> dict:
    """Each figure of ``figures_of(row)`` (nested ones flattened to ``figure.key``) as seed
    statistics of the mean over the drones of that seed."""
    by_seed: dict = {}
    for r in rows:
        for key, value in flatten(figures_of(r)).items():
            by_seed.setdefault(key, {}).setdefault(r["seed"], []).append(value)
    return {key: seed_stats([mean_defined(v) for v in seeds.values()])
            for key, seeds in by_seed.items()}


def flatten(figures: dict, prefix: str = "") -> dict:
    out = {}
    for key, value in figures.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out |= flatten(value, f"{name}.")
        else:
            out[name] = value
    return out

