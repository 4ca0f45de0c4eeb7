"""The detector file: the calibrated alarm settings of one model, kept beside it.

``diag latency`` chooses the decision rule's threshold (and the CUSUM drift) on calibration
flights, ``diag enroll`` on the held-out healthy recordings of the drone it enrols; those
numbers belong to the model they were chosen for, so they are written to
``MODEL.detector.json`` next to ``MODEL.pt``. ``StreamingDetector``, ``diag watch`` and the
README's snippet read it by default, so the alarm a user meets is the calibrated one, not the
rule's bare default. The file records the model file's SHA-256: settings chosen for another
(retrained) model are ignored with a warning rather than silently applied.
"""

from __future__ import annotations

import hashlib
import json
import warnings
from pathlib import Path

from diag.online.rules import make_rule
from propsim.io.errors import UserError
from propsim.io.files import write_json

SUFFIX = ".detector.json"
FORMAT = "propdiag-detector"
RULE_KEYS = {"cusum": ("threshold", "drift"), "k_of_n": ("threshold", "k", "n")}


def detector_path(model_path: str | Path) -> Path:
    """``fleet/my_drone.pt`` -> ``fleet/my_drone.detector.json``; an export keeps its suffix,
    ``fleet/my_drone.onnx`` -> ``fleet/my_drone.onnx.detector.json``, so a model and its export
    in one folder never share (and overwrite) one file."""
    model_path = Path(model_path)
    if model_path.suffix.lower() == ".onnx":
        return model_path.with_name(model_path.name + SUFFIX)
    return model_path.with_name(model_path.stem + SUFFIX)


def write_detector_file(model_path: str | Path, latency: dict) -> Path:
    """Keep the rule ``diag latency`` chose (a ``measure_latency`` result) beside the model."""
    rule = latency["rule"]
    return write_rule_file(model_path, {"rule": rule, **{k: latency[k] for k in RULE_KEYS[rule]}},
                           latency["every_n_hops"], latency["window_s"], "diag latency",
                           f"{latency['calibration']['episodes']} calibration flights of "
                           f"{latency['flight_s']:g} s on "
                           f"{', '.join(Path(a).stem for a in latency['airframes'])}",
                           latency["calibration"]["target_reached"])


def write_rule_file(model_path: str | Path, rule: dict, every_n_hops: int, window_s: float,
                    calibrated_by: str, calibrated_on: str, target_reached: bool | None) -> Path:
    """Keep a calibrated rule (``rule``: its name and numbers) beside the model; ``calibrated_by``
    is the command that chose it, ``calibrated_on`` what it heard; ``target_reached`` None: the
    rule was set by a margin, not for a false-alarm target."""
    record = {"format": FORMAT, "model_sha256": _sha256(model_path), **rule,
              "every_n_hops": every_n_hops, "window_s": window_s,
              "calibrated_by": calibrated_by, "calibrated_on": calibrated_on,
              "target_reached": target_reached}
    path = detector_path(model_path)
    write_json(path, record)
    return path


def read_detector_file(model_path: str | Path | None) -> dict | None:
    """The calibrated settings of this model file, or None when there are none (or stale)."""
    if model_path is None or not str(model_path):
        return None
    path = detector_path(model_path)
    if not path.is_file() or not Path(model_path).is_file():
        return None
    try:
        record = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise UserError(f"{path}: not a readable detector file: {exc}") from None
    if not isinstance(record, dict) or record.get("format") != FORMAT \
            or record.get("rule") not in RULE_KEYS:
        raise UserError(f"{path}: not a propdiag detector file (no '{FORMAT}' marker or rule)")
    if record.get("model_sha256") != _sha256(model_path):
        warnings.warn(f"{path} was calibrated for another version of {model_path}; using the "
                      f"rule's defaults (run diag latency again)", stacklevel=3)
        return None
    return record


def carry_detector_file(model_path: str | Path, exported_path: str | Path) -> Path | None:
    """Give an exported copy of a model (its ``.onnx``) the settings calibrated for the model.

    The export computes the same P(faulty) (fp32 to 1e-7, int8 to about 1e-2), so the threshold
    chosen for the ``.pt`` serves the copy; the record names where it came from. None when the
    model has no current settings.
    """
    record = read_detector_file(model_path)
    if record is None:
        return None
    record = {**record, "model_sha256": _sha256(exported_path),
              "calibrated_on": f"{record['calibrated_on']}, for {Path(model_path).name}"}
    path = detector_path(exported_path)
    write_json(path, record)
    return path


def calibrated_rule(record: dict):
    """The decision rule a detector file describes."""
    return make_rule(record["rule"], **{k: record[k] for k in RULE_KEYS[record["rule"]]})


def describe_settings(rule, record: dict | None) -> str:
    """One line for the console: the rule's numbers and where they come from."""
    numbers = ", ".join(f"{k} {v:.3g}" if isinstance(v, float) else f"{k} {v}"
                        for k, v in rule.describe().items() if k != "rule")
    source = (f"calibrated by {record.get('calibrated_by', 'diag latency')} on "
              f"{record['calibrated_on']}" if record else
              "uncalibrated defaults: run diag latency on this model to choose them")
    return f"{rule.describe()['rule']}, {numbers}; {source}"


def _sha256(path: str | Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()
