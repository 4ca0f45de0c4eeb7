"""The detector file: the calibrated alarm settings of one model, kept beside it.

``diag latency`` chooses the decision rule's threshold (and the CUSUM drift) on calibration
flights, ``diag enroll`` on the held-out healthy recordings of the drone it enrols; those
numbers belong to the model they were chosen for, so they are written to
``MODEL.detector.json`` next to ``MODEL.pt``. ``StreamingDetector``, ``diag watch`` and the
README's snippet read it by default, so the alarm a user meets is the calibrated one, not the
rule's bare default. The file records the model file's SHA-256: settings chosen for another
(retrained) model are ignored with a warning rather than silently applied. It also records the
hop the settings were chosen at (``hop_s``; files without it were made at the environment's
0.1 s): a rule counts hops, so at another hop its numbers mean something else.

The file is read as strictly as every YAML (``propsim.io.schema``): every key typed and
bounded, unknown and missing keys refused, in one line naming the file and the key; the rule's
numbers by the rule's own bounds (``diag.online.rules.rule_problem``). A file is checked the
same way before it is written.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import re
import warnings
from dataclasses import dataclass
from pathlib import Path

from diag.core.feature_settings import MAX_WINDOW_S
from diag.online.rules import RULES, SETTINGS, make_rule, rule_problem
from propsim.io.errors import UserError
from propsim.io.files import write_json
from propsim.io.schema import build, spec

SUFFIX = ".detector.json"
FORMAT = "propdiag-detector"
RULE_KEYS = SETTINGS
MAX_DETECTOR_BYTES = 100_000  # a detector file is a few hundred bytes
MAX_EVERY_N_HOPS = 1000  # beyond it a flight is judged a few times at most (100 s at 0.1 s)
MAX_TEXT = 1000  # calibrated_by, calibrated_on: printed in one line
_SHA256 = re.compile(r"[0-9a-f]{64}")


@dataclass(frozen=True, kw_only=True)
class DetectorRecord:
    """What a detector file holds. The rule's numbers: threshold and drift (cusum) or threshold,
    k and n (k_of_n); ``target_reached`` (true, false or null) is checked beside the schema,
    which has no true/false type."""
    format: str = spec(choices=(FORMAT,))
    model_sha256: str
    rule: str = spec(choices=tuple(RULES))
    threshold: float
    drift: float | None = None
    k: int | None = None
    n: int | None = None
    every_n_hops: int = spec(ge=1, le=MAX_EVERY_N_HOPS)
    window_s: float = spec(gt=0, le=MAX_WINDOW_S)
    hop_s: float | None = spec(None, gt=0, le=MAX_WINDOW_S)  # None: made before it was kept
    calibrated_by: str = "diag latency"  # files of diag latency made before it was kept
    calibrated_on: str

    def problem(self):
        if not _SHA256.fullmatch(self.model_sha256):
            return "model_sha256", f"must be 64 lowercase hex digits, got {self.model_sha256!r}"
        mine = RULE_KEYS[self.rule]
        for key in ("drift", "k", "n"):
            value = getattr(self, key)
            if key in mine and value is None:
                return key, f"required key of a {self.rule} rule is missing"
            if key not in mine and value is not None:
                return key, (f"not a setting of a {self.rule} rule (it has "
                             f"{', '.join(mine)})")
        problem = rule_problem(self.rule, {k: getattr(self, k) for k in mine})
        if problem:
            return problem
        for key in ("calibrated_by", "calibrated_on"):
            text = getattr(self, key)
            if not 0 < len(text) <= MAX_TEXT or not text.isprintable():
                return key, f"must be one printable line of 1 to {MAX_TEXT} characters"
        return None


def check_kept_settings(every_n_hops, window_s=None) -> None:
    """Refuse, before a calibration starts, what its detector file could not hold."""
    if isinstance(every_n_hops, bool) or not isinstance(every_n_hops, int) or not \
            1 <= every_n_hops <= MAX_EVERY_N_HOPS:
        raise UserError(f"every_n_hops: a whole number from 1 to {MAX_EVERY_N_HOPS}, got "
                        f"{every_n_hops!r}")
    if window_s is not None and not (math.isfinite(window_s) and 0 < window_s <= MAX_WINDOW_S):
        raise UserError(f"window_s: seconds > 0 and at most {MAX_WINDOW_S:g}, got {window_s}")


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
                           latency["calibration"]["target_reached"], latency.get("hop_s"))


def write_rule_file(model_path: str | Path, rule: dict, every_n_hops: int, window_s: float,
                    calibrated_by: str, calibrated_on: str, target_reached: bool | None,
                    hop_s: float | None = None) -> Path:
    """Keep a calibrated rule (``rule``: its name and numbers) beside the model; ``calibrated_by``
    is the command that chose it, ``calibrated_on`` what it heard; ``target_reached`` None: the
    rule was set by a margin, not for a false-alarm target; ``hop_s``: the hop it was chosen at
    (None: the environment's, ``diag.online.detect.DEFAULT_HOP_S``). The record is checked as a
    reader checks it, so a file that could not be read back is never written."""
    record = {"format": FORMAT, "model_sha256": _sha256(model_path), **rule,
              "every_n_hops": every_n_hops, "window_s": window_s,
              "hop_s": _environment_hop_s() if hop_s is None else hop_s,
              "calibrated_by": calibrated_by, "calibrated_on": calibrated_on,
              "target_reached": target_reached}
    path = detector_path(model_path)
    write_json(path, checked_record(record, path))
    return path


def read_detector_file(model_path: str | Path | None) -> dict | None:
    """The calibrated settings of this model file, or None when there are none (or stale).
    A file that is there but not a valid detector file is refused in one line."""
    if model_path is None or not str(model_path):
        return None
    path = detector_path(model_path)
    if not path.is_file() or not Path(model_path).is_file():
        return None
    record = checked_record(_parse(path), path)
    if record["model_sha256"] != _sha256(model_path):
        warnings.warn(f"{path} was calibrated for another version of {model_path}; using the "
                      f"rule's defaults (run diag latency again)", stacklevel=3)
        return None
    return record


def checked_record(data, path: str | Path) -> dict:
    """A detector file's mapping checked key by key (``DetectorRecord``), as a plain dict of
    the keys that apply to its rule."""
    if not isinstance(data, dict):
        build(DetectorRecord, data, "", str(path))  # says: top level: expected a mapping
    if data.get("format") != FORMAT:
        raise UserError(f"{path}: format: not a propdiag detector file (expected "
                        f"'{FORMAT}', got {data.get('format')!r})")
    data = dict(data)
    reached = data.pop("target_reached", None)
    if not (reached is None or isinstance(reached, bool)):
        raise UserError(f"{path}: target_reached: expected true, false or null, got "
                        f"{reached!r}")
    record = build(DetectorRecord, data, "", str(path))
    out = {k: v for k, v in dataclasses.asdict(record).items()
           if v is not None or k not in ("drift", "k", "n")}
    return {**out, "target_reached": reached}


def _parse(path: Path):
    try:
        with open(path, "rb") as handle:
            raw = handle.read(MAX_DETECTOR_BYTES + 1)
    except OSError as exc:
        raise UserError(f"{path}: not a readable detector file: {exc.strerror or exc}") from None
    if len(raw) > MAX_DETECTOR_BYTES:
        raise UserError(f"{path}: larger than {MAX_DETECTOR_BYTES // 1000} kB; not a detector "
                        f"file")
    try:
        return json.loads(raw.decode("utf-8"), object_pairs_hook=_unique_keys,
                          parse_constant=_no_constant)
    except UnicodeDecodeError:
        raise UserError(f"{path}: not a readable detector file: not UTF-8 text") from None
    except RecursionError:
        raise UserError(f"{path}: not a readable detector file: nested too deep") from None
    except ValueError as exc:
        raise UserError(f"{path}: not a readable detector file: {exc}") from None


def _unique_keys(pairs: list) -> dict:
    seen = {}
    for key, value in pairs:
        if key in seen:
            raise ValueError(f"key {key!r} is given twice")
        seen[key] = value
    return seen


def _no_constant(name: str):
    raise ValueError(f"{name} is not a number JSON allows")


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
    write_json(path, checked_record(record, path))
    return path


def calibrated_rule(record: dict):
    """The decision rule a detector file describes."""
    return make_rule(record["rule"], **{k: record[k] for k in RULE_KEYS[record["rule"]]})


def chosen_rule(record: dict | None, name: str, given: dict) -> tuple:
    """Rule ``name`` with the numbers ``given`` (a user's), each other number from the detector
    file when it holds this rule, else the rule's default; and where each number came from
    (``given``, ``calibrated`` or ``default``), for ``describe_settings``."""
    calibrated = (calibrated_rule(record).describe() if record and record["rule"] == name
                  else {})
    settings = {**make_rule(name).describe(), **calibrated, **given}
    settings.pop("rule")
    sources = {k: "given" if k in given else "calibrated" if k in calibrated else "default"
               for k in settings}
    return make_rule(name, **settings), sources


def describe_settings(rule, record: dict | None, sources: dict | None = None) -> str:
    """One line for the console: the rule's numbers and where each comes from. ``sources``
    (from ``chosen_rule``) None: all from ``record``, or all defaults when it is None."""
    described = rule.describe()
    name = described.pop("rule")
    if sources is None:
        sources = dict.fromkeys(described, "calibrated" if record else "default")
    kinds = set(sources.values())
    mixed = len(kinds) > 1
    numbers = ", ".join((f"{k} {v:.3g}" if isinstance(v, float) else f"{k} {v}")
                        + (" (given)" if mixed and sources[k] == "given" else "")
                        for k, v in described.items())
    rest = "the rest " if mixed else ""
    if "calibrated" in kinds:
        source = (f"{rest}calibrated by {record['calibrated_by']} on "
                  f"{record['calibrated_on']}")
    elif "default" in kinds:
        source = (f"{rest}uncalibrated defaults: run diag latency on this model to choose "
                  f"{'them' if not mixed else 'calibrated ones'}")
    else:
        source = "as given, not calibrated"
    return f"{name}, {numbers}; {source}"


def calibrated_hop_s(record: dict) -> float:
    """The hop a detector file's settings were chosen at (a file made before the hop was kept:
    the environment's, the only one diag latency and diag enroll ever used)."""
    return _environment_hop_s() if record.get("hop_s") is None else record["hop_s"]


def _environment_hop_s() -> float:
    from diag.online.detect import DEFAULT_HOP_S  # detect imports this module

    return DEFAULT_HOP_S


def hop_matches(record: dict, hop_s: float) -> bool:
    """Whether a detector file's settings were chosen at this hop."""
    return math.isclose(hop_s, calibrated_hop_s(record), rel_tol=1e-6)


def check_hop(record: dict | None, hop_s: float, model_path) -> None:
    """Refuse, in one line, to apply settings chosen at another hop: a rule counts hops (its
    CUSUM threshold sums one log-odds per hop, every_n_hops skips hops), so at another hop its
    numbers alarm at other times."""
    if record is None or hop_matches(record, hop_s):
        return
    at = calibrated_hop_s(record)
    raise UserError(f"{detector_path(model_path)}: hop_s: its settings were calibrated at hops "
                    f"of {at:g} s, not {hop_s:g} s, and a rule counts hops; stream at {at:g} s "
                    f"(diag watch --hop-s {at:g}), or set the whole rule yourself (diag watch: "
                    f"--threshold and the rule's other numbers; StreamingDetector: "
                    f"calibrated=False)")


def _sha256(path: str | Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()
