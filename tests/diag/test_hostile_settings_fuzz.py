"""A seeded fuzz over the two settings files a user can hand-edit (issue 25, "keep the attack"):
a detector file (``diag.online.detector_file``) and an export's ``propdiag`` metadata
(``diag.core.onnx_model``). Any mutation either loads to values inside their bounds, or is
refused with one ``UserError`` line naming the file; never another exception.

The metadata fuzz rewrites the checksums after each edit, so an edit reaches every check behind
the checksum (feature settings, frames, classes against the graph), not only the checksum."""

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, seed, settings
from hypothesis import strategies as st

from diag.core.feature_settings import MAX_WINDOW_S
from diag.online.detector_file import (
    MAX_EVERY_N_HOPS,
    calibrated_rule,
    describe_settings,
    detector_path,
    read_detector_file,
    write_detector_file,
)
from diag.online.rules import RULES, SETTINGS, rule_problem
from propsim.io.errors import UserError
from tests.diag.edits import apply_edits

FUZZ = settings(max_examples=200, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture])
LATENCY = {"rule": "cusum", "threshold": 3.5, "drift": 0.25, "every_n_hops": 2,
           "window_s": 1.0, "flight_s": 30.0, "hop_s": 0.1, "airframes": ["quad_b.yaml"],
           "calibration": {"episodes": 40, "target_reached": True}}
JSON = st.recursive(
    st.none() | st.booleans() | st.integers(-10 ** 30, 10 ** 30)
    | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=8)
    | st.sampled_from([0, 1, 2, -1, 0.5, 1e308, -1e308, 5e-324, 10 ** 9, "cusum", "k_of_n",
                       "healthy", "faulty", "propdiag-detector", "a" * 64, "\n", ""]),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner,
                                                                max_size=4),
    max_leaves=8)


def _one_line_naming(exc: UserError, path) -> None:
    text = str(exc)
    assert str(path) in text and "\n" not in text, text


# ---- detector files ----

DETECTOR_KEYS = ["format", "model_sha256", "rule", "threshold", "drift", "k", "n",
                 "every_n_hops", "window_s", "hop_s", "calibrated_by", "calibrated_on",
                 "target_reached", "extra"]
TEXT_EDITS = st.sampled_from([
    lambda t: t[: len(t) // 2], lambda t: t.replace("3.5", "NaN"),
    lambda t: t.replace("3.5", "1e400"), lambda t: t.replace("0.25", "-Infinity"),
    lambda t: t.replace("2,", "2" + "0" * 5000 + ","), lambda t: t.replace("{", "{" * 3, 1),
    lambda t: t.replace('"rule"', '"rule": "k_of_n", "rule"'), lambda t: "\ufeff" + t,
    lambda t: t.encode("utf-16").decode("latin-1"), lambda t: "[" * 50_000 + t,
    lambda t: t + "garbage", lambda t: t.replace('"', "'"), lambda t: ""])


@pytest.fixture
def model(tmp_path):
    """A stand-in model file: the detector file reads nothing of it but its bytes' SHA-256."""
    path = tmp_path / "m.pt"
    path.write_bytes(b"a model")
    return path


def _check_bounded(record: dict) -> None:
    """What a detector file that loads must hold: every number in its bounds, a rule that
    builds, a line that prints."""
    assert record["rule"] in RULES and rule_problem(
        record["rule"], {k: record[k] for k in SETTINGS[record["rule"]]}) is None
    assert math.isfinite(record["threshold"])
    every = record["every_n_hops"]
    assert isinstance(every, int) and not isinstance(every, bool)
    assert 1 <= every <= MAX_EVERY_N_HOPS
    assert math.isfinite(record["window_s"]) and 0 < record["window_s"] <= MAX_WINDOW_S
    hop = record.get("hop_s")
    assert hop is None or (math.isfinite(hop) and 0 < hop <= MAX_WINDOW_S)
    assert record["target_reached"] in (None, True, False)
    line = describe_settings(calibrated_rule(record), record)
    assert "\n" not in line


@seed(25)
@FUZZ
@given(edits=st.lists(st.one_of(
    st.tuples(st.just("set"), st.sampled_from(DETECTOR_KEYS), JSON),
    st.tuples(st.just("drop"), st.sampled_from(DETECTOR_KEYS), st.none()),
    st.tuples(st.just("whole"), st.none(), JSON),
    st.tuples(st.just("text"), st.none(), TEXT_EDITS)), min_size=1, max_size=3))
def test_fuzzed_detector_files_load_bounded_or_are_refused_in_one_line(model, edits):
    path = write_detector_file(model, LATENCY)
    data = json.loads(path.read_text())
    text = None
    for kind, key, value in edits:
        if kind == "set" and isinstance(data, dict):
            data[key] = value
        elif kind == "drop" and isinstance(data, dict):
            data.pop(key, None)
        elif kind == "whole":
            data = value
        elif kind == "text":
            text = value(json.dumps(data) if text is None else text)
    try:
        path.write_text(json.dumps(data) if text is None else text, encoding="utf-8",
                        errors="surrogatepass")
    except ValueError:  # a float JSON cannot write (NaN is written, so this is rare)
        return
    try:
        record = read_detector_file(model)
    except UserError as exc:
        _one_line_naming(exc, detector_path(model))
        return
    if record is not None:
        _check_bounded(record)


# ---- ONNX metadata ----

onnx = pytest.importorskip("onnx")
pytest.importorskip("onnxruntime")

from diag.core.onnx_model import checksums, load_onnx_model  # noqa: E402

META_KEYS = ["format", "format_version", "version", "model", "model_kwargs", "features",
             "classes", "fixed_frames", "precision", "train_config", "metrics", "source",
             "features.hop", "features.n_fft", "features.sample_rate", "features.fmin_hz",
             "features.fmax_hz", "features.scale", "features.window_s", "features.colour",
             "model_kwargs.n_classes", "model_kwargs.window_frames", "model_kwargs.width",
             "extra"]
CLASSES = st.sampled_from([["healthy", "faulty"], ["faulty", "healthy"], ["healthy"],
                           ["healthy", "faulty", "other"], ["healthy", "healthy"], [],
                           ["healthy", 1]])


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """A tiny graph with a valid export's metadata: [batch, 510, frames] in, the first two
    rows' mean over frames out, normalised into class probabilities. Small, so each example
    opens in milliseconds, and of our shape, so an edit is judged by the checks, not by ORT."""
    from onnx import TensorProto, helper, numpy_helper

    from diag.core.feature_settings import FeatureSettings

    features = FeatureSettings()
    record = {"format": "propdiag-onnx", "format_version": 2, "version": "0", "model": "propnet",
              "model_kwargs": {"n_classes": 2}, "features": features.to_dict(),
              "classes": ["healthy", "faulty"], "fixed_frames": None, "precision": "fp32",
              "train_config": {}, "metrics": {}, "source": "m.pt"}
    nodes = [helper.make_node("ReduceMean", ["spectrogram"], ["m"], axes=[2], keepdims=0),
             helper.make_node("Slice", ["m", "starts", "ends", "axes"], ["two"]),
             helper.make_node("Softmax", ["two"], ["probabilities"], axis=1)]
    graph = helper.make_graph(
        nodes, "fuzz",
        [helper.make_tensor_value_info("spectrogram", TensorProto.FLOAT,
                                       ["batch", features.n_bins, "frames"])],
        [helper.make_tensor_value_info("probabilities", TensorProto.FLOAT, ["batch", 2])],
        initializer=[numpy_helper.from_array(np.array(v), k)
                     for k, v in (("starts", [0]), ("ends", [2]), ("axes", [1]))])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    path = tmp_path_factory.mktemp("meta_fuzz") / "base.onnx"
    _save(model, record, path)
    assert load_onnx_model(path).classes == ["healthy", "faulty"]  # the base opens
    return model, record


def _save(model, record, path) -> None:
    text = json.dumps({**record, "checksums": checksums(record)})
    del model.metadata_props[:]
    entry = model.metadata_props.add()
    entry.key, entry.value = "propdiag", text
    onnx.save(model, str(path))


@seed(25)
@FUZZ
@given(edits=st.lists(st.one_of(st.tuples(st.sampled_from(META_KEYS), JSON),
                                st.tuples(st.just("classes"), CLASSES)), min_size=1, max_size=3))
def test_fuzzed_metadata_with_fresh_checksums_opens_bounded_or_is_refused(exported, tmp_path,
                                                                          edits):
    model, base = exported
    record = json.loads(json.dumps(base))
    apply_edits(record, edits)
    path = tmp_path / "fuzzed.onnx"
    try:
        _save(model, record, path)
    except ValueError:  # NaN in JSON is allowed; this is a float JSON cannot write at all
        return
    try:
        opened = load_onnx_model(path)
    except UserError as exc:
        _one_line_naming(exc, path)
        return
    # A class list in another order is a user's own (its checksum rewritten), not a bound.
    assert "healthy" in opened.classes and len(set(opened.classes)) == len(opened.classes) == 2
    assert opened.precision in ("fp32", "int8")
    assert opened.fixed_frames is None
    settings_ = opened.features
    assert settings_.n_bins == 510 and 0 < settings_.hop <= settings_.n_fft
    assert all(math.isfinite(v) for v in settings_.to_dict().values()
               if isinstance(v, float))
