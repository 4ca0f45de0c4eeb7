"""diag export: the ONNX graph judges like the torch model, carries the feature settings, and
bad requests are refused with one line and nothing written."""

import numpy as np
import pytest
import torch

from diag.cli import main
from diag.core.features import FeatureSettings, clip_spectrogram
from diag.core.model_file import load_model

onnx = pytest.importorskip("onnx")
pytest.importorskip("onnxruntime")

from diag.core.onnx_model import load_onnx_model  # noqa: E402


def _windows(quad_b, n=24, frames=28):
    clips = sorted((quad_b / "clips").glob("*.wav"))
    specs = [clip_spectrogram(p, FeatureSettings()) for p in clips]
    return [s[:, i:i + frames] for s in specs for i in (0, 20)][:n]


@pytest.mark.slow
def test_fp32_matches_torch_and_passes_the_checker(untrained, onnx_models, quad_b):
    onnx.checker.check_model(onnx.load(str(onnx_models[0])), full_check=True)
    windows = _windows(quad_b)
    torch_p = load_model(untrained).window_probabilities(windows)
    onnx_p = load_onnx_model(onnx_models[0]).window_probabilities([w.numpy() for w in windows])
    assert np.abs(torch_p - onnx_p).max() <= 1e-4


def test_any_clip_length_for_propnet(untrained, onnx_models):
    spec = torch.randn(FeatureSettings().n_bins, 61)
    torch_p = load_model(untrained).window_probabilities([spec])
    assert np.abs(load_onnx_model(onnx_models[0]).window_probabilities([spec.numpy()])
                  - torch_p).max() <= 1e-4


def test_int8_is_smaller_and_close(untrained, onnx_models, quad_b):
    fp32, int8 = onnx_models
    assert int8.stat().st_size < 0.28 * fp32.stat().st_size
    windows = [w.numpy() for w in _windows(quad_b)]
    model8 = load_onnx_model(int8)
    assert model8.precision == "int8"
    p32 = load_onnx_model(fp32).window_probabilities(windows)[:, 1]
    assert np.abs(model8.window_probabilities(windows)[:, 1] - p32).max() < 0.05


def test_int8_quantises_every_weight_but_the_one_channel_convolution(onnx_models):
    graph = onnx.load(str(onnx_models[1])).graph
    tensors = {t.name: onnx.numpy_helper.to_array(t) for t in graph.initializer}
    made_by = {out: node for node in graph.node for out in node.output}
    weights = [node.input[1] for node in graph.node if node.op_type in ("Conv", "Gemm")]
    fp32 = [tensors[w].shape for w in weights if w in tensors]
    int8 = [tensors[made_by[w].input[0]].dtype for w in weights if w not in tensors]
    assert fp32 == [(8, 1, 3, 3)] and int8 == [np.int8] * 5  # 4 convolutions and the head
    assert not any(n.op_type == "BatchNormalization" for n in graph.node)  # folded on export
    assert not graph.value_info and not any("quantized" in name for name in tensors)


def test_metadata_carries_the_feature_settings(onnx_models):
    model = load_onnx_model(onnx_models[0])
    assert model.features == FeatureSettings() and model.classes == ["healthy", "faulty"]
    assert model.name == "propnet" and model.fixed_frames is None


def _refused(capsys, argv, match, written=None):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "error:" in err and match in err, err
    if written is not None:
        assert not written.exists() and not list(written.parent.glob(f".{written.name}*"))


def test_a_model_file_that_is_not_ours(tmp_path, capsys):
    (tmp_path / "x.pt").write_bytes(b"not a model")
    out = tmp_path / "x.onnx"
    _refused(capsys, ["export", "--model", str(tmp_path / "x.pt"), "--out", str(out)],
             "not a propdiag model file", out)


def test_calibration_clips_that_do_not_exist(untrained, tmp_path, capsys):
    out = tmp_path / "m.onnx"
    _refused(capsys, ["export", "--model", str(untrained), "--out", str(out), "--int8",
                      "--calibration", str(tmp_path / "missing.wav")],
             "missing.wav: no such file", out)


def test_calibration_folder_without_audio(untrained, tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    out = tmp_path / "m.onnx"
    _refused(capsys, ["export", "--model", str(untrained), "--out", str(out), "--int8",
                      "--calibration", str(tmp_path / "empty")], "a folder with no audio files",
             out)


def test_int8_without_calibration(untrained, tmp_path, capsys):
    out = tmp_path / "m.onnx"
    _refused(capsys, ["export", "--model", str(untrained), "--out", str(out), "--int8"],
             "--int8 needs --calibration", out)


def test_an_onnx_without_our_metadata(tmp_path, capsys, quad_b):
    graph = onnx.helper.make_graph(
        [onnx.helper.make_node("Identity", ["spectrogram"], ["probabilities"])], "g",
        [onnx.helper.make_tensor_value_info("spectrogram", onnx.TensorProto.FLOAT, [1, 2])],
        [onnx.helper.make_tensor_value_info("probabilities", onnx.TensorProto.FLOAT, [1, 2])])
    foreign = tmp_path / "foreign.onnx"
    onnx.save(onnx.helper.make_model(graph, opset_imports=[onnx.helper.make_opsetid("", 17)]),
              str(foreign))
    clip = next((quad_b / "clips").glob("*.wav"))
    _refused(capsys, ["predict", "--model", str(foreign), str(clip)], "without propdiag's metadata")


@pytest.mark.parametrize("command", ["predict", "watch"])
def test_an_onnx_file_that_is_not_onnx(tmp_path, capsys, quad_b, command):
    (tmp_path / "junk.onnx").write_bytes(b"not a graph")
    clip = next((quad_b / "clips").glob("*.wav"))
    _refused(capsys, [command, "--model", str(tmp_path / "junk.onnx"), str(clip)],
             "junk.onnx: not a readable ONNX model")


def test_mismatched_audio_is_refused_like_the_pt(onnx_models, tmp_path, capsys):
    import soundfile as sf

    sf.write(tmp_path / "slow.wav", np.full(6000 * 2, 0.1, np.float32), 6000, subtype="FLOAT")
    _refused(capsys, ["predict", "--model", str(onnx_models[0]), str(tmp_path / "slow.wav")],
             "features reach 4000 Hz")


def test_features_other_than_the_files_are_refused(onnx_models):
    from propsim.io.errors import UserError

    with pytest.raises(UserError, match="feature settings do not match"):
        load_onnx_model(onnx_models[0], features=FeatureSettings(n_fft=1024))


def test_paper_cnn_exports_with_its_fixed_window(tmp_path):
    from diag.core.model_file import save_model
    from diag.core.models import build_model
    from diag.core.onnx_export import export_onnx

    settings = FeatureSettings()
    torch.manual_seed(0)
    model = build_model("paper_cnn", n_freq=settings.n_bins, n_frames=28).eval()
    pt = save_model(tmp_path / "paper.pt", model, "paper_cnn", settings, ["healthy", "faulty"])
    exported = load_onnx_model(export_onnx(pt, tmp_path / "paper.onnx"))
    assert exported.fixed_frames == 28
    windows = [torch.randn(settings.n_bins, 28) for _ in range(3)]
    assert np.abs(exported.window_probabilities([w.numpy() for w in windows])
                  - load_model(pt).window_probabilities(windows)).max() <= 1e-4
