"""Opening and running an ``.onnx`` takes bounded memory, whatever its graph holds (issue 25,
item 4: a 3 KB graph whose [20000, 20000] tensor took 1.78 GB): its windows are sized from the
declared shapes before one is made, nothing is folded when a session opens, and what a run
allocates is capped by ONNX Runtime's arena, so the graph is refused in one line instead."""

import json
import resource

import numpy as np
import pytest

from diag.cli import main
from diag.core import onnx_model

onnx = pytest.importorskip("onnx")
ort = pytest.importorskip("onnxruntime")

from onnx import TensorProto, helper, numpy_helper  # noqa: E402

from diag.core.onnx_model import checksums, load_onnx_model  # noqa: E402

MB = 1 << 20


def _graph(source, out, nodes, initializers, frames="frames", record_edit=None):
    """A graph of our own making, [batch, 510, frames] in and [batch, 2] out as declared,
    carrying ``source``'s metadata (edited by ``record_edit``, checksums rewritten)."""
    graph = helper.make_graph(
        nodes, "hostile",
        [helper.make_tensor_value_info("spectrogram", TensorProto.FLOAT, ["batch", 510, frames])],
        [helper.make_tensor_value_info("probabilities", TensorProto.FLOAT, ["batch", 2])],
        initializer=[numpy_helper.from_array(np.asarray(v), k) for k, v in initializers])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    record = json.loads(onnx.load(str(source)).metadata_props[0].value)
    record.pop("checksums")
    if record_edit:
        record_edit(record)
    entry = model.metadata_props.add()
    entry.key, entry.value = "propdiag", json.dumps({**record, "checksums": checksums(record)})
    onnx.save(model, str(out))
    return out


def _halves_plus(mean_of: str):
    """Nodes giving (0.5, 0.5) + 0 * (the mean of ``mean_of``) + 0 * (the input's mean): class
    probabilities that depend on the tensor ``mean_of``, so the graph must build it."""
    return [helper.make_node("ReduceMean", [mean_of], ["m"], keepdims=0),
            helper.make_node("ReduceMean", ["spectrogram"], ["s"], axes=[1, 2], keepdims=1),
            helper.make_node("Mul", ["s", "zero"], ["z"]),  # [batch, 1]
            helper.make_node("Mul", ["m", "zero"], ["zm"]),
            helper.make_node("Add", ["z", "zm"], ["zz"]),
            helper.make_node("Squeeze", ["zz", "last"], ["col"]),
            helper.make_node("Add", ["col", "half"], ["probabilities"])]


def _peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # kB on Linux


@pytest.mark.parametrize("how", ["constant", "from_input"])
def test_a_graph_building_a_huge_tensor_inside_is_refused_in_bounded_memory(
        onnx_models, how, tmp_path, capsys):
    """Its declared shapes are ours; only running (or folding) it would build 1.6 GB."""
    if how == "constant":  # a constant of [20000, 20000]: folded at open, or built at run
        nodes = [helper.make_node("ConstantOfShape", ["size"], ["big"],
                                  value=numpy_helper.from_array(np.array([0.5], np.float32)))]
        extra = [("size", np.array([20000, 20000]))]
    else:  # the input tiled up to [batch, 510 * 200, frames * 100]: 1.1 GB for the probe
        nodes = [helper.make_node("Tile", ["spectrogram", "reps"], ["big"])]
        extra = [("reps", np.array([1, 200, 100]))]
    bad = _graph(onnx_models[0], tmp_path / "inside.onnx", nodes + _halves_plus("big"),
                 extra + [("zero", np.array(0, np.float32)), ("last", np.array([1])),
                          ("half", np.array([0.5, 0.5], np.float32))])
    before = _peak_mb()
    assert main(["predict", "--model", str(bad), str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(bad) in err and "GB a propdiag graph may hold" in err, err
    assert _peak_mb() - before < 400  # the tensor would be 1100 MB or more


def test_the_same_graph_with_a_small_tensor_still_opens(onnx_models, tmp_path):
    """The cap refuses only sizes no model of ours reaches."""
    nodes = [helper.make_node("ConstantOfShape", ["size"], ["big"],
                              value=numpy_helper.from_array(np.array([0.5], np.float32)))]
    ok = _graph(onnx_models[0], tmp_path / "small.onnx", nodes + _halves_plus("big"),
                [("size", np.array([200, 200])), ("zero", np.array(0, np.float32)),
                 ("last", np.array([1])), ("half", np.array([0.5, 0.5], np.float32))])
    model = load_onnx_model(ok)
    probs = model.window_probabilities([np.ones((510, 28), np.float32)])
    assert probs.tolist() == [[0.5, 0.5]]


def test_a_window_beyond_any_model_is_refused_before_one_is_made(onnx_models, tmp_path, capsys,
                                                                 monkeypatch):
    """fixed_frames 100,000 (in range for a number) with a graph that takes them: a window of
    204 MB and a batch of 64 of them; refused from the sizes alone."""
    bad = _graph(onnx_models[0], tmp_path / "wide.onnx",
                 [helper.make_node("ReduceMean", ["spectrogram"], ["m"], axes=[2], keepdims=0),
                  helper.make_node("Slice", ["m", "starts", "ends", "axes"], ["probabilities"])],
                 [("starts", np.array([0])), ("ends", np.array([2])), ("axes", np.array([1]))],
                 frames=100_000, record_edit=lambda r: r.update(fixed_frames=100_000))

    def ran(*args, **kwargs):
        raise AssertionError("a window was judged")

    monkeypatch.setattr(onnx_model.OnnxModel, "window_probabilities", ran)
    assert main(["predict", "--model", str(bad), str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(bad) in err and "fixed_frames" in err, err
    assert "510 frequency rows x 100000 frames" in err


def test_an_export_of_ours_opens_without_folding_and_judges_a_minute(onnx_models, tmp_path):
    import soundfile as sf

    rate = 16000
    t = np.arange(55 * rate) / rate
    x = sum(0.1 * np.sin(2 * np.pi * f * t) for f in (80, 160, 320, 1170))
    path = tmp_path / "minute.wav"
    sf.write(path, x.astype(np.float32), rate, subtype="FLOAT")
    for exported in onnx_models:
        [row] = onnx_model.predict(exported, [path])
        assert row["predicted"] in ("healthy", "faulty"), row
    assert "ConstantFolding" in onnx_model.DISABLED_OPTIMIZERS
