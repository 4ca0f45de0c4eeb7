"""A streamnet exported with its state: ONNX Runtime steps it as torch does, and a file whose
ring, frame rate or state shapes disagree is refused with one line naming file and field."""

import json

import numpy as np
import pytest
import soundfile as sf
import torch

from diag.core.features import FeatureSettings
from diag.core.model_file import save_model
from diag.core.models import build_model
from diag.core.onnx_export import export_onnx
from diag.core.onnx_model import METADATA_KEY, load_onnx_model
from diag.core.onnx_stream import OnnxStreamModel
from diag.online.detect import StreamingDetector, hop_probabilities
from diag.online.recording import hop_decisions, open_recording
from propsim.io.errors import UserError

onnx = pytest.importorskip("onnx")
SETTINGS = FeatureSettings()


def stream_file(folder, window_frames=28):
    torch.manual_seed(2)
    model = build_model("streamnet", n_freq=SETTINGS.n_bins, window_frames=window_frames,
                        frame_rate_hz=SETTINGS.sample_rate / SETTINGS.hop, recent_frames=8)
    for norm in model.modules():
        if isinstance(norm, torch.nn.BatchNorm2d):
            norm.running_mean.uniform_(-0.5, 0.5)
            norm.running_var.uniform_(0.5, 2.0)
    return save_model(folder / f"s{window_frames}.pt", model.eval(), "streamnet", SETTINGS,
                      ["healthy", "faulty"])


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    folder = tmp_path_factory.mktemp("stream_onnx")
    pt = stream_file(folder)
    return pt, export_onnx(pt, folder / "s.onnx")


def flight(seconds=4.0):
    rng = np.random.default_rng(0)
    t = np.arange(int(seconds * 16000)) / 16000
    x = sum(0.1 * np.sin(2 * np.pi * f * t) for f in (80, 160, 320, 1170))
    return (x * (1 + 0.5 * np.sin(2 * np.pi * 0.3 * t))
            + 0.02 * rng.standard_normal(len(t))).astype(np.float32)


def test_onnx_runtime_steps_the_stream_as_torch_judges_its_windows(exported, tmp_path):
    pt, path = exported
    model = load_onnx_model(path, threads=1)
    assert isinstance(model, OnnxStreamModel) and model.ring_frames == 24
    x, hop = flight(), 1600
    expected = hop_probabilities(StreamingDetector(pt, calibrated=False), x, hop)
    detector = StreamingDetector(model, calibrated=False)
    live = np.array([detector.update(x[e - hop:e]).p_faulty
                     for e in range(hop, len(x) + 1, hop)])
    np.testing.assert_allclose(live, expected, atol=1e-5, equal_nan=True)
    np.testing.assert_allclose(hop_probabilities(detector, x, hop), expected, atol=1e-5,
                               equal_nan=True)
    sf.write(tmp_path / "f.wav", x, 16000, subtype="FLOAT")  # diag watch's path, in blocks
    recording = open_recording(tmp_path / "f.wav", detector, block=5000)
    watched = [p for _, p, _, _ in hop_decisions(detector, recording, hop)]
    np.testing.assert_allclose(watched, expected, atol=1e-5, equal_nan=True)


def edit_metadata(path, out, **changes):
    graph = onnx.load(str(path))
    record = json.loads(graph.metadata_props[0].value)
    record.update(changes)
    graph.metadata_props[0].value = json.dumps(record)
    assert graph.metadata_props[0].key == METADATA_KEY
    onnx.save(graph, str(out))
    return out


@pytest.mark.parametrize("field,value", [("ring_frames", 30), ("frame_rate_hz", 50.0),
                                         ("state", [["ring", [1, 64, 16, 30]]])])
def test_tampered_stream_metadata_is_refused_naming_the_field(exported, tmp_path, field, value):
    bad = edit_metadata(exported[1], tmp_path / "bad.onnx", **{field: value})
    with pytest.raises(UserError, match=f"metadata {field} is") as refused:
        load_onnx_model(bad)
    assert str(bad) in str(refused.value) and "\n" not in str(refused.value)


def test_a_graph_whose_state_shapes_are_not_its_metadatas_is_refused(exported, tmp_path):
    other = export_onnx(stream_file(tmp_path, window_frames=32), tmp_path / "other.onnx")
    record = json.loads(onnx.load(str(other)).metadata_props[0].value)
    bad = edit_metadata(exported[1], tmp_path / "bad.onnx", **record)  # ring 28, graph's 24
    with pytest.raises(UserError, match="the step graph's ring is") as refused:
        load_onnx_model(bad)
    assert str(bad) in str(refused.value)


def test_int8_of_a_streamnet_is_refused_in_one_line(exported, tmp_path):
    with pytest.raises(UserError, match="--int8 of a streamnet"):
        export_onnx(exported[0], tmp_path / "q.onnx", int8=True, calibration=[exported[0]])


def test_diag_export_of_a_streamnet_says_its_graph_takes_frames_and_state(exported, tmp_path,
                                                                       capsys):
    from diag.cli import main

    assert main(["export", "--model", str(exported[0]), "--out", str(tmp_path / "c.onnx")]) == 0
    said = capsys.readouterr().out
    assert "new spectrogram frames and the stream's state" in said and "windows" not in said
