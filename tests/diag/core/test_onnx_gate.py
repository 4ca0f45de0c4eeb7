"""The ONNX path held to the rules the .pt path keeps (issue 25, items 2 to 6): hostile audio
gets the same outcome on both runtimes, long files are read in blocks, calibration clips are
admitted, an existing file is not replaced unforced, and tampered metadata or graphs are
refused in one line naming the file and the field."""

import json

import numpy as np
import pytest
import soundfile as sf
from hypothesis import HealthCheck, given, seed, settings
from hypothesis import strategies as st

from diag.cli import main
from diag.core import admission
from diag.core.evaluate import predict as torch_predict
from propsim.io import audio_blocks
from tests.diag.edits import apply_edits

onnx = pytest.importorskip("onnx")
ort = pytest.importorskip("onnxruntime")

from onnx import TensorProto, helper, numpy_helper  # noqa: E402

from diag.core.onnx_model import load_onnx_model  # noqa: E402
from diag.core.onnx_model import predict as onnx_predict  # noqa: E402

RATE = 16000


def _write(path, x, rate=RATE):
    sf.write(path, np.asarray(x, np.float32), rate, subtype="FLOAT")
    return path


def _flight(path, seconds=2.0, rate=RATE, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(int(rate * seconds)) / rate
    x = sum(0.1 * np.sin(2 * np.pi * f * t) for f in (80, 160, 320, 1170))
    return _write(path, x + 0.02 * rng.standard_normal(len(t)), rate)


def _refused(capsys, argv, *names):
    """Exit 2 and one line on stderr holding each of ``names``."""
    assert main([str(a) for a in argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "error:" in err, err
    assert all(str(n) in err for n in names), err
    return err


@pytest.fixture
def hostile(tmp_path):
    """Files a judge must refuse or flag, and one it judges, by name."""
    n = 2 * RATE
    folder = tmp_path / "hostile"
    folder.mkdir()
    (folder / "junk.wav").write_text("not audio")
    nan = np.full(n, 0.1)
    nan[5] = np.nan
    return {
        "silence": _write(folder / "silence.wav", np.zeros(n)),
        "dc": _write(folder / "dc.wav", np.full(n, 0.5)),
        "loud": _write(folder / "loud.wav",  # +120 dBFS
                       1e6 * np.sin(2 * np.pi * 300 * np.arange(n) / RATE)),
        "noise": _write(folder / "noise.wav", 0.1 * np.random.default_rng(1).standard_normal(n)),
        "short": _write(folder / "short.wav", np.full(1000, 0.1)),
        "slow": _write(folder / "slow.wav", np.full(n, 0.1), 6000),
        "nan": _write(folder / "nan.wav", nan),
        "junk": folder / "junk.wav",
        "flight": _flight(folder / "flight.wav"),
    }


def _outcome(row):
    return {k: v for k, v in row.items() if k != "p_faulty"}


def test_hostile_audio_has_the_same_outcome_on_both_runtimes(untrained, onnx_models, hostile):
    files = list(hostile.values())
    ours, theirs = onnx_predict(onnx_models[0], files), torch_predict(untrained, files)
    assert [_outcome(r) for r in ours] == [_outcome(r) for r in theirs]
    by_name = dict(zip(hostile, ours))
    assert "silent" in by_name["silence"]["error"] and "+60 dBFS" in by_name["loud"]["error"]
    assert by_name["dc"]["predicted"] is None and "no rotor heard" in by_name["dc"]["note"]
    judged = [(a["p_faulty"], b["p_faulty"]) for a, b in zip(ours, theirs)
              if a.get("p_faulty") is not None]
    assert len(judged) == 1 and abs(judged[0][0] - judged[0][1]) < 1e-3


def test_predict_on_onnx_prints_what_the_pt_prints(untrained, onnx_models, hostile, capsys):
    files = [hostile[k] for k in ("silence", "dc", "loud", "junk", "noise")]
    said = []
    for model in (untrained, onnx_models[0]):
        assert main(["predict", "--model", str(model), *map(str, files)]) == 2
        said.append(capsys.readouterr())
    assert said[0].out == said[1].out and said[0].err == said[1].err
    assert "dc.wav  (no rotor heard" in said[1].out and "loud.wav: peak" in said[1].err
    assert "3 of 5 files could not be judged" in said[1].err  # dc and noise flagged, not failed


@pytest.fixture(scope="module")
def paper_cnn(tmp_path_factory):
    """A paper_cnn model file (fixed windows) and its export."""
    import torch

    from diag.core.features import FeatureSettings
    from diag.core.model_file import save_model
    from diag.core.models import build_model
    from diag.core.onnx_export import export_onnx

    folder = tmp_path_factory.mktemp("gate_cnn")
    torch.manual_seed(0)
    features = FeatureSettings()
    pt = save_model(folder / "cnn.pt", build_model("paper_cnn", n_freq=features.n_bins,
                                                   n_frames=29).eval(),
                    "paper_cnn", features, ["healthy", "faulty"], {"window_s": 1.0})
    return pt, export_onnx(pt, folder / "cnn.onnx")


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["propnet", "paper_cnn"])
def test_a_long_file_is_read_in_blocks_on_onnx_as_on_pt(kind, untrained, onnx_models, paper_cnn,
                                                        tmp_path, monkeypatch):
    pt, exported = (untrained, onnx_models[0]) if kind == "propnet" else paper_cnn
    path = _flight(tmp_path / "long.wav", 12.0, 48000)
    monkeypatch.setattr(audio_blocks, "LONG_S", 5.0)
    monkeypatch.setattr(audio_blocks, "BLOCK", 40_000)
    [theirs] = torch_predict(pt, [path])

    def whole(*args, **kwargs):
        raise AssertionError("a long file read whole")

    monkeypatch.setattr(admission, "read_audio", whole)
    [ours] = onnx_predict(exported, [path])
    assert ours["windows"] == theirs["windows"] > 1
    assert ours["p_faulty"] == pytest.approx(theirs["p_faulty"], abs=1e-3)
    assert ours["max_p_faulty"] == pytest.approx(theirs["max_p_faulty"], abs=1e-3)
    assert ours["predicted"] == theirs["predicted"]


def test_a_silent_long_file_is_refused_on_onnx_as_on_pt(untrained, onnx_models, tmp_path,
                                                        monkeypatch):
    monkeypatch.setattr(audio_blocks, "LONG_S", 1.0)
    path = _write(tmp_path / "quiet.wav", np.zeros(3 * RATE))
    [ours], [theirs] = onnx_predict(onnx_models[0], [path]), torch_predict(untrained, [path])
    assert ours == theirs and "quiet.wav: silent" in ours["error"]


def test_paper_cnn_on_onnx_refuses_a_short_clip_in_seconds_as_on_pt(paper_cnn, tmp_path):
    path = _flight(tmp_path / "half.wav", 0.5)
    [ours], [theirs] = onnx_predict(paper_cnn[1], [path]), torch_predict(paper_cnn[0], [path])
    assert ours == theirs and "shorter than the" in ours["error"]


# Item 2: calibration clips are admitted before anything is traced or quantised.

@pytest.mark.parametrize("bad, says", [("silence", "silent"), ("noise", "no rotor heard"),
                                       ("loud", "+60 dBFS")])
def test_int8_calibration_on_clips_without_a_rotor_is_refused_first(untrained, hostile, bad,
                                                                   says, tmp_path, capsys,
                                                                   monkeypatch):
    from diag.core import onnx_export

    def traced(*args):
        raise AssertionError("traced before the calibration clips were admitted")

    monkeypatch.setattr(onnx_export, "_trace", traced)
    folder = tmp_path / "calibration"
    folder.mkdir()
    hostile["flight"].rename(folder / "flight.wav")
    hostile[bad].rename(folder / hostile[bad].name)
    out = tmp_path / "m.onnx"
    _refused(capsys, ["export", "--model", untrained, "--out", out, "--int8", "--calibration",
                      folder], "calibration", hostile[bad].name, says)
    assert not out.exists()


# Item 3: an existing file that is not an export of ours is replaced only with --force.

def test_export_does_not_replace_a_file_that_is_not_an_onnx_model(untrained, tmp_path, capsys):
    notes = tmp_path / "notes.onnx"
    notes.write_text("my notes")
    _refused(capsys, ["export", "--model", untrained, "--out", notes], notes, "--force")
    assert notes.read_text() == "my notes"
    assert main(["export", "--model", str(untrained), "--out", str(notes), "--force"]) == 0
    assert load_onnx_model(notes).classes == ["healthy", "faulty"]
    # An export of ours is replaced as before, without --force.
    assert main(["export", "--model", str(untrained), "--out", str(notes)]) == 0


# Item 4: tampered metadata, each refused in one line naming the file and the field.

def _tampered(source, out, edit):
    model = onnx.load(str(source))
    record = json.loads(model.metadata_props[0].value)
    edit(record)
    model.metadata_props[0].value = json.dumps(record)
    onnx.save(model, str(out))
    return out


def _set(key, value, inner=None):
    def edit(record):
        if inner is None:
            record[key] = value
        else:
            record[key][inner] = value
    return edit


def _drop(key):
    return lambda record: record.pop(key)


TAMPERED = [
    ("swapped", _set("classes", ["faulty", "healthy"]), "field classes"),
    ("twice", _set("classes", ["healthy", "healthy"]), "classes must be"),
    ("no_healthy", _set("classes", ["ok", "faulty"]), "classes must be"),
    ("not_list", _set("classes", "healthy"), "field classes"),
    ("three", _set("classes", ["healthy", "faulty", "other"]), "3 classes"),
    ("hop", _set("features", 256, "hop"), "field features"),
    ("hop_text", _set("features", "512", "hop"), "hop"),
    ("n_fft", _set("features", 1024, "n_fft"), "frequency rows"),
    ("fmax", _set("features", 1e9, "fmax_hz"), "fmax_hz"),
    ("unknown", _set("features", 1, "colour"), "colour"),
    ("features_list", _set("features", [1, 2]), "field features"),
    ("fixed_given", _set("fixed_frames", 28), "fixed_frames"),
    ("fixed_text", _set("fixed_frames", "28"), "fixed_frames"),
    ("fixed_negative", _set("fixed_frames", -1), "fixed_frames"),
    ("fixed_bool", _set("fixed_frames", True), "fixed_frames"),
    ("window", _set("model_kwargs", 0, "window_frames"), "window_frames"),
    ("kwargs", _set("model_kwargs", 10 ** 9, "n_classes"), "model_kwargs.n_classes"),
    ("version_text", _set("format_version", "2"), "format_version"),
    ("version_old", _set("format_version", 1), "format 1"),
    ("precision", _set("precision", "int4"), "precision"),
    ("train_config", _set("train_config", {"window_s": 5.0}), "field train_config"),
    ("checksums", _drop("checksums"), "checksums"),
    ("model", _set("model", 7), "field model"),
]


@pytest.mark.parametrize("name, edit, field", TAMPERED, ids=[t[0] for t in TAMPERED])
def test_tampered_metadata_is_refused_naming_the_file_and_field(onnx_models, hostile, name,
                                                                edit, field, tmp_path, capsys):
    bad = _tampered(onnx_models[0], tmp_path / f"{name}.onnx", edit)
    _refused(capsys, ["predict", "--model", bad, hostile["flight"]], bad, field)


def test_an_export_carries_checksums_that_opening_checks(onnx_models, paper_cnn):
    for path in (*onnx_models, paper_cnn[1]):
        record = json.loads(onnx.load(str(path)).metadata_props[0].value)
        assert record["format_version"] == 2 and "classes" in record["checksums"]
        load_onnx_model(path)  # untouched, so accepted


# Item 4: graphs that do not give class probabilities, with the export's own metadata.

def _grafted(source, out, nodes, output_shape, initializers=()):
    """A graph of our own making carrying ``source``'s metadata, checksums intact."""
    graph = helper.make_graph(
        nodes, "hostile",
        [helper.make_tensor_value_info("spectrogram", TensorProto.FLOAT, ["batch", 510, "frames"])],
        [helper.make_tensor_value_info("probabilities", TensorProto.FLOAT, output_shape)],
        initializer=[numpy_helper.from_array(np.asarray(v), k) for k, v in initializers])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.metadata_props.extend(onnx.load(str(source)).metadata_props)
    onnx.save(model, str(out))
    return out


def _offsets(source, out, offsets):
    """Output: the first two rows' mean over frames (0 for a zero window) plus ``offsets``."""
    nodes = [helper.make_node("ReduceMean", ["spectrogram"], ["m"], axes=[2], keepdims=0),
             helper.make_node("Slice", ["m", "starts", "ends", "axes"], ["two"]),
             helper.make_node("Add", ["two", "offsets"], ["probabilities"])]
    return _grafted(source, out, nodes, ["batch", 2],
                    [("starts", np.array([0])), ("ends", np.array([2])), ("axes", np.array([1])),
                     ("offsets", np.array(offsets, np.float32))])


@pytest.mark.parametrize("offsets", [[5.0, -4.0], [0.5, 0.7], [np.nan, 0.5]],
                         ids=["negative", "sum", "nan"])
def test_an_output_that_is_not_a_probability_is_refused_at_load(onnx_models, hostile, offsets,
                                                                tmp_path, capsys):
    bad = _offsets(onnx_models[0], tmp_path / "logits.onnx", offsets)
    _refused(capsys, ["predict", "--model", bad, hostile["flight"]], bad, "probabilities",
             "not class probabilities")


def test_an_output_checked_on_every_run_not_only_the_probe(onnx_models, hostile, tmp_path,
                                                           capsys):
    # (0.5 - max, 0.5 + max): class probabilities for the zero probe, not for a clip.
    nodes = [helper.make_node("ReduceMax", ["spectrogram"], ["top"], axes=[1, 2], keepdims=0),
             helper.make_node("Unsqueeze", ["top", "one"], ["column"]),
             helper.make_node("Sub", ["half", "column"], ["low"]),
             helper.make_node("Add", ["half", "column"], ["high"]),
             helper.make_node("Concat", ["low", "high"], ["probabilities"], axis=1)]
    bad = _grafted(onnx_models[0], tmp_path / "drift.onnx", nodes, ["batch", 2],
                   [("one", np.array([1])), ("half", np.array(0.5, np.float32))])
    assert load_onnx_model(bad).classes == ["healthy", "faulty"]
    _refused(capsys, ["predict", "--model", bad, hostile["flight"]], bad,
             "not class probabilities")


@pytest.mark.parametrize("shape", [[20000, 20000], ["batch", 4000], ["batch", 2, 1]])
def test_a_graph_declaring_another_output_is_refused_before_it_runs(onnx_models, hostile, shape,
                                                                    tmp_path, capsys,
                                                                    monkeypatch):
    nodes = [helper.make_node("ConstantOfShape", ["size"], ["probabilities"],
                              value=numpy_helper.from_array(np.array([0.5], np.float32)))]
    bad = _grafted(onnx_models[0], tmp_path / "huge.onnx", nodes, shape,
                   [("size", np.array([1 if d == "batch" else d for d in shape]))])

    def ran(*args, **kwargs):
        raise AssertionError("the graph was run")

    monkeypatch.setattr(ort.InferenceSession, "run", ran)
    _refused(capsys, ["predict", "--model", bad, hostile["flight"]], bad, "output",
             "need [batch, 2]")


def test_a_graph_whose_output_is_not_what_it_declares_is_refused(onnx_models, hostile,
                                                                 tmp_path, capsys):
    # Declared [batch, 2], but gives 3 columns: the probe's size is checked too.
    nodes = [helper.make_node("ReduceMean", ["spectrogram"], ["m"], axes=[2], keepdims=0),
             helper.make_node("Slice", ["m", "starts", "ends", "axes"], ["probabilities"])]
    bad = _grafted(onnx_models[0], tmp_path / "wide.onnx", nodes, ["batch", 2],
                   [("starts", np.array([0])), ("ends", np.array([3])), ("axes", np.array([1]))])
    _refused(capsys, ["predict", "--model", bad, hostile["flight"]], bad, "probabilities")


def test_a_graph_taking_other_frequency_rows_is_refused(onnx_models, hostile, tmp_path, capsys):
    model = onnx.load(str(onnx_models[0]))
    model.graph.input[0].type.tensor_type.shape.dim[1].dim_value = 255
    bad = tmp_path / "rows.onnx"
    onnx.save(model, str(bad))
    _refused(capsys, ["predict", "--model", bad, hostile["flight"]], bad, "frequency rows")


# A seeded fuzz over the metadata: any value in any field opens or is refused in one line.

KEYS = ["format", "format_version", "version", "model", "model_kwargs", "features", "classes",
        "fixed_frames", "precision", "train_config", "metrics", "source", "checksums",
        "features.hop", "features.n_fft", "features.sample_rate", "features.fmin_hz",
        "features.scale", "model_kwargs.n_classes", "model_kwargs.window_frames",
        "checksums.classes", "extra"]
JSON = st.recursive(
    st.none() | st.booleans() | st.integers(-10 ** 12, 10 ** 12)
    | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=8)
    | st.sampled_from(["healthy", "faulty", "fp32", "int8", "propnet", "propdiag-onnx"]),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner,
                                                                max_size=4),
    max_leaves=8)


@seed(25)
@settings(max_examples=60, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(edits=st.lists(st.tuples(st.sampled_from(KEYS), JSON), min_size=1, max_size=3))
def test_fuzzed_metadata_opens_or_is_refused_in_one_line(onnx_models, tmp_path, edits):
    from propsim.io.errors import UserError

    bad = _tampered(onnx_models[0], tmp_path / "fuzzed.onnx",
                    lambda record: apply_edits(record, edits))
    try:
        load_onnx_model(bad)
    except UserError as exc:
        assert str(bad) in str(exc) and "\n" not in str(exc)
