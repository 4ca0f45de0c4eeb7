"""Where ``diag latency``'s true alarms point: the broken rotor named from the flight's rpm log
and the kind of damage from its speed rise (``localise``)."""

from __future__ import annotations

import numpy as np

from diag.online.localise import severity_boundary, severity_kind, speed_rise


def rotor_and_severity(calibration: list, cal_alarms: list, reported: list,
                       alarms: list) -> dict:
    """Name the broken rotor at each true alarm from the rpm log and the damage kind from its
    speed rise (the boundary set on the calibration flights' true alarms); accuracies over
    the reported flights whose break was heard."""
    def heard(flights, times):
        return [(f, int(round(a * f["sample_rate"] / f["hop_samples"])) - 1)
                for f, a in zip(flights, times)
                if a is not None and f["onset_s"] is not None and a > f["onset_s"]
                and f.get("rotor_rpm") is not None]

    rises: dict = {}
    for f, hop in heard(calibration, cal_alarms):
        rises.setdefault(f["condition"], []).append(float(
            speed_rise(f["rotor_rpm"], hop)[f["faulty_rotor"]]))
    boundary = severity_boundary(rises)
    kinds = tuple(k for _, k in sorted((np.median(v), k) for k, v in rises.items()))
    named, kind_right, calls = 0, 0, {}
    pairs = heard(reported, alarms)
    for f, hop in pairs:
        rise = speed_rise(f["rotor_rpm"], hop)
        rotor = int(np.argmax(rise))
        named += rotor == f["faulty_rotor"]
        kind = None if boundary is None else severity_kind(float(rise[rotor]), boundary, kinds)
        kind_right += kind == f["condition"]
        calls[f["seed"]] = {"named_rotor": rotor, "severity_estimate": kind}
    return {"localisation_accuracy": named / len(pairs) if pairs else None,
            "severity_accuracy": kind_right / len(pairs) if pairs and boundary else None,
            "severity_boundary_log_speed_rise": boundary, "localised_flights": len(pairs),
            "calls": calls}
