"""The ONNX Runtime path: diag predict, diag watch and the StreamingDetector on an exported
model, with torch made unimportable, judging as the torch model does."""

import json
import subprocess
import sys

import numpy as np
import pytest

from diag.core.evaluate import predict as torch_predict
from diag.online.detect import StreamingDetector

pytest.importorskip("onnxruntime")

from diag.core.onnx_model import predict as onnx_predict  # noqa: E402

# An import hook that refuses torch (a None in sys.modules would break scipy's own probing).
NO_TORCH = """
import sys
class NoTorch:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] == "torch":
            raise ModuleNotFoundError("No module named 'torch' (made unimportable)")
sys.meta_path.insert(0, NoTorch())
from diag.cli import main
sys.exit(main(sys.argv[1:]))
"""


def _diag_without_torch(*argv) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", NO_TORCH, *map(str, argv)], capture_output=True,
                          text=True, timeout=120)


def _clips(quad_b, n=4):
    return sorted((quad_b / "clips").glob("*.wav"))[::9][:n]


@pytest.mark.slow
def test_predict_and_watch_need_no_torch(onnx_models, quad_b):
    clips = _clips(quad_b)
    done = _diag_without_torch("predict", "--model", onnx_models[0], *clips, "--json")
    assert done.returncode == 0, done.stderr
    rows = json.loads(done.stdout)
    assert [r["path"] for r in rows] == [str(c) for c in clips]
    watched = _diag_without_torch("watch", "--model", onnx_models[1], clips[-1], "--json")
    assert watched.returncode == 0, watched.stderr
    assert "alarm_s" in json.loads(watched.stdout)


@pytest.mark.slow
def test_torch_really_is_unimportable_there(untrained, quad_b):
    done = _diag_without_torch("predict", "--model", untrained, _clips(quad_b)[0])
    assert done.returncode != 0 and "torch" in done.stderr


def test_onnx_predict_agrees_with_torch(untrained, onnx_models, quad_b):
    clips = _clips(quad_b)
    ours = [r["p_faulty"] for r in onnx_predict(onnx_models[0], clips)]
    theirs = [r["p_faulty"] for r in torch_predict(untrained, clips)]
    # The spectrogram is made in numpy here, in torch there: float rounding apart.
    assert np.abs(np.array(ours) - theirs).max() < 1e-3


@pytest.mark.slow
def test_streaming_detector_on_onnx_hears_what_torch_hears(untrained, onnx_models, quad_b):
    import soundfile as sf

    samples = np.concatenate([sf.read(c, dtype="float32")[0] for c in _clips(quad_b)])
    p = {}
    for name, model in (("torch", untrained), ("onnx", onnx_models[0])):
        detector = StreamingDetector(model)
        assert detector.loaded.backend == name.replace("onnx", "onnxruntime")
        p[name] = np.array([detector.update(samples[i:i + 1600]).p_faulty
                            for i in range(0, len(samples) - 1599, 1600)])
    judged = ~np.isnan(p["torch"])
    assert judged.sum() > 50 and np.array_equal(judged, ~np.isnan(p["onnx"]))
    assert np.abs(p["torch"][judged] - p["onnx"][judged]).max() < 1e-3


@pytest.mark.slow
def test_an_order_tracked_model_judges_alike_on_onnx_runtime(quad_b, tmp_path):
    # Order tracking is numpy in both paths, so the exported model needs nothing more.
    import torch

    from diag.core.features import FeatureSettings
    from diag.core.model_file import save_model
    from diag.core.models import build_model
    from diag.core.onnx_export import export_onnx

    features = FeatureSettings(order_bpf_hz=128.0)
    torch.manual_seed(0)
    pt = save_model(tmp_path / "orders.pt", build_model("propnet", n_freq=features.n_bins).eval(),
                    "propnet", features, ["healthy", "faulty"])
    exported = export_onnx(pt, tmp_path / "orders.onnx")
    clips = _clips(quad_b, n=2)
    ours = [r["p_faulty"] for r in onnx_predict(exported, clips)]
    theirs = [r["p_faulty"] for r in torch_predict(pt, clips)]
    assert np.abs(np.array(ours) - theirs).max() < 1e-3


@pytest.mark.parametrize("row, ok", [([0.3, 0.7], True), ([1.0005, -0.0005], True),
                                     ([0.6, 0.6], False), ([1.2, -0.2], False),
                                     ([np.nan, 0.5], False), ([np.inf, 0.0], False)])
def test_probabilities_are_checked_alike_for_one_step_and_a_batch(row, ok):
    from diag.core.onnx_model import check_probabilities
    from propsim.io.errors import UserError

    for rows in (1, 40):  # one stream step (Python floats) and a batch of windows (numpy)
        out = np.tile(np.array(row, np.float32), (rows, 1))
        if ok:
            check_probabilities(out, rows, 2, "m.onnx")
        else:
            with pytest.raises(UserError, match="m.onnx: the graph's output .* not class"):
                check_probabilities(out, rows, 2, "m.onnx")
