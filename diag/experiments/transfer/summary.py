"""metrics.json of a transfer experiment: every figure of the seeds' results as the mean over the
held-out airframes per seed, then ``seed_stats`` over seeds; per airframe too where the report
shows it.

A figure that a slice cannot give on some airframe (ROC-AUC of a slice without faults, a band
without clips) is left out of that airframe's mean; where no airframe gives it, it is None.
"""

from __future__ import annotations

from pathlib import Path

from diag.experiments.common import mean_defined, models_made, seed_stats
from diag.experiments.transfer.ceiling import CEILING
from diag.experiments.transfer.leave_one_out import FLEET, left_out
from diag.experiments.transfer.slices import AUDIBLE, BURIED, SnrBands

BASELINE = "baseline"  # the shaft-order baseline, scored beside every network
FIGURES = ("accuracy", "roc_auc")


def summarise(exp, data, seeds, networks, sets, run_dir: Path, wall_s: float) -> dict:
    """Mean over seeds of every figure (each seed's figure the mean over held-out airframes),
    and per airframe; every model file the run made under ``models``."""
    shots = [str(k) for k in exp.protocol.learning_curve]
    names, ms = list(data["targets"]), methods(exp)
    conditions = sorted({c for s in seeds for a in names
                         for c in s["targets"][a][ms[0]][shots[-1]]["by_condition"]})
    fleet = _curves(seeds, names, shots, ms)
    heard = {a: f"{seeds[0]['targets'][a]['audible_faults']} of "
                f"{seeds[0]['targets'][a]['faults']}" for a in names}
    buried = {a: f"{seeds[0]['targets'][a]['faults'] - seeds[0]['targets'][a]['audible_faults']}"
                 f" of {seeds[0]['targets'][a]['faults']}" for a in names}
    by_condition = {m: {k: {c: _over(seeds, names, m, k, lambda r, c=c: r["by_condition"][c])
                            for c in conditions} for k in shots} for m in ms}
    loo = {"leave_one_out": {**_curves(seeds, names, shots, ms, lambda t: t["leave_one_out"]),
                             "pretrained_models": {a: _paths(networks[left_out(a)])
                                                   for a in names},
                             "pretrained_on": {a: list(map(str, sets[left_out(a)]))
                                               for a in names}}
           } if exp.protocol.leave_one_out else {}
    return {"experiment": exp.name, "seeds": list(exp.protocol.seeds), "targets": names,
            "learning_curve": fleet["learning_curve"], "per_airframe": fleet["per_airframe"],
            "roc_auc": {"learning_curve": _curve(seeds, names, shots, ms,
                                                 lambda r: r["roc_auc"])},
            "ceiling": _ceiling(exp, data, seeds, names, ms),
            "audible": {"min_signature_db": exp.protocol.audible_db, "faults_heard": heard,
                        **fleet["audible"], **_sliced(seeds, names, shots, ms, AUDIBLE)},
            "buried": {"max_signature_db": exp.protocol.audible_db, "faults_buried": buried,
                       **_sliced(seeds, names, shots, ms, BURIED)},
            "snr_bands": _bands(exp, seeds, names, shots, ms),
            "by_condition": by_condition, **loo, "noise": data["noise"],
            "fleet_models": _paths(networks[FLEET]),
            "models": models_made(run_dir),
            "wall_s": round(wall_s, 1), "seed_wall_s": [s.get("wall_s") for s in seeds],
            "config": exp.to_dict()}


def methods(exp) -> tuple[str, ...]:
    """The experiment's networks, then the shaft-order baseline: the rows of every table."""
    return (*exp.networks, BASELINE)


def _curves(seeds, names, shots, ms, view=lambda target: target) -> dict:
    """The learning curves of one way of pretraining (``view`` picks its part of a target's
    result): mean over airframes then seeds, per airframe, and on the audible faults."""
    def curve(pick, airframes=names):
        return _curve(seeds, airframes, shots, ms, pick, view)

    return {"learning_curve": curve(lambda r: r["accuracy"]),
            "per_airframe": {a: curve(lambda r: r["accuracy"], [a]) for a in names},
            "audible": {"learning_curve": curve(lambda r: r[AUDIBLE]["accuracy"])}}


def _curve(seeds, airframes, shots, ms, pick, view=lambda target: target) -> dict:
    return {m: {k: _over(seeds, airframes, m, k, pick, view) for k in shots} for m in ms}


def _sliced(seeds, names, shots, ms, slice_name: str) -> dict:
    """Accuracy and ROC-AUC on one slice of the test sets: the learning curve of accuracy (as
    the audible part always had it), of ROC-AUC, and the ceiling's of both."""
    def pick(figure):
        return lambda r: r[slice_name][figure]

    return {"learning_curve": _curve(seeds, names, shots, ms, pick("accuracy")),
            "roc_auc": _curve(seeds, names, shots, ms, pick("roc_auc")),
            CEILING: {f: _ceiling_stats(seeds, names, ms, pick(f)) for f in FIGURES}}


def _bands(exp, seeds, names, shots, ms) -> dict:
    """Per SNR band: its clips over all airframes, and accuracy and ROC-AUC at every K and of
    the ceiling."""
    bands = SnrBands.even(exp.target_data.test_snr_db, exp.protocol.snr_bands)
    out = {"edges": list(bands.edges), "clips": {}, "bands": {}}
    for label in bands.labels:
        def pick(figure, label=label):
            return lambda r: r["snr_bands"][label][figure]

        out["clips"][label] = {c: sum(seeds[0]["targets"][a]["band_clips"][label][c]
                                      for a in names) for c in ("healthy", "faulty")}
        out["bands"][label] = {
            **{f: _curve(seeds, names, shots, ms, pick(f)) for f in FIGURES},
            CEILING: {f: _ceiling_stats(seeds, names, ms, pick(f)) for f in FIGURES}}
    return out


def _ceiling(exp, data, seeds, names, ms) -> dict:
    """The ceiling's accuracy and ROC-AUC on the whole test sets, and its accuracy per
    airframe; with the pool it trained on."""
    return {"trained_on": "each airframe's whole pool alone; networks from scratch, "
                          f"epochs: {exp.training.finetune_epochs}",
            "pool_clips": {a: seeds[0]["targets"][a]["pool_clips"] for a in names},
            **{f: _ceiling_stats(seeds, names, ms, lambda r, f=f: r[f]) for f in FIGURES},
            "per_airframe": {a: _ceiling_stats(seeds, [a], ms, lambda r: r["accuracy"])
                             for a in names}}


def _ceiling_stats(seeds, airframes, ms, pick) -> dict:
    return {m: seed_stats([mean_defined([pick(s["targets"][a][CEILING][m]) for a in airframes])
                           for s in seeds]) for m in ms}


def _over(seeds, airframes, method, k, pick, view=lambda target: target):
    """``pick`` of one method at K, mean over ``airframes`` per seed, then over seeds."""
    return seed_stats([mean_defined([pick(view(s["targets"][a])[method][k])
                                      for a in airframes]) for s in seeds])


def _paths(models: dict) -> dict:
    return {m: str(p) for m, p in models.items()}
