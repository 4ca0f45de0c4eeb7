"""`diag enroll --model`: a streamnet embeds for enrolment as propnet does, and its enrolled
detector is judged the same by torch and by ONNX Runtime; a model that cannot embed is refused
in one line, and an older file (no trunk_model recorded) still has a propnet trunk."""

import numpy as np
import pytest
import torch

from diag.cli import main
from diag.core.features import FeatureSettings
from diag.core.model_file import load_model, save_model
from diag.core.models import EnrolledDetector, PropNet, build_model, window_arguments
from diag.enrolment.recordings import WINDOW_S
from propsim.io.errors import UserError
from tests.diag.enrolment.conftest import predicted

SETTINGS = FeatureSettings()


def _trunk(folder, name: str):
    """A trunk file of ``name``, untrained, its batch norm statistics away from 0 and 1."""
    torch.manual_seed(3)
    model = build_model(name, n_freq=SETTINGS.n_bins,
                        **window_arguments(name, SETTINGS, WINDOW_S))
    for norm in model.modules():
        if isinstance(norm, torch.nn.BatchNorm2d):
            norm.running_mean.uniform_(-0.5, 0.5)
            norm.running_var.uniform_(0.5, 2.0)
    return save_model(folder / f"{name}.pt", model.eval(), name, SETTINGS,
                      ["healthy", "faulty"])


@pytest.fixture(scope="module")
def stream_enrolled(flights, tmp_path_factory):
    folder = tmp_path_factory.mktemp("stream_enrolled")
    out = folder / "my_drone.pt"
    assert main(["enroll", str(flights["enrol"]), "--out", str(out), "--noise", "synthetic",
                 "--model", str(_trunk(folder, "streamnet"))]) == 0
    return out


@pytest.mark.slow
def test_a_streamnet_trunk_enrols_and_its_held_out_windows_sit_at_the_asked_rate(
        stream_enrolled):
    loaded = load_model(stream_enrolled)
    assert loaded.name == "enrolled" and loaded.model.kwargs["trunk_model"] == "streamnet"
    # the whole window's mean and the last quarter second's, each as mean and max over bands
    assert loaded.model.kwargs["dim"] == 4 * loaded.model.kwargs["trunk"]["channels"][-1]
    assert loaded.metrics["held_out_false_alarms"] <= 0.02  # 1% asked


def test_a_streamnet_embeds_what_its_head_reads():
    model = build_model("streamnet", n_freq=SETTINGS.n_bins,
                        **window_arguments("streamnet", SETTINGS, WINDOW_S)).eval()
    x = torch.randn(3, SETTINGS.n_bins, model.fixed_frames)
    with torch.no_grad():
        assert torch.allclose(model.head(model.embed(x)), model(x), atol=1e-6)


@pytest.mark.slow
def test_the_export_of_a_streamnet_enrolled_detector_judges_as_the_model_does(
        stream_enrolled, flights, tmp_path, capsys):
    pytest.importorskip("onnxruntime")
    exported = tmp_path / "my_drone.onnx"
    assert main(["export", "--model", str(stream_enrolled), "--out", str(exported)]) == 0
    files = [flights[k] for k in ("healthy_a", "broken_a")]
    assert np.allclose(predicted(capsys, stream_enrolled, files),
                       predicted(capsys, exported, files), atol=1e-4)


def test_a_model_that_cannot_embed_is_refused_in_one_line(silent, tmp_path, capsys):
    trunk = _trunk(tmp_path, "paper_cnn")
    code = main(["enroll", str(silent), "--out", str(tmp_path / "m.pt"), "--model", str(trunk)])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "embeds windows with a propnet or streamnet model, got paper_cnn" in err
    assert not (tmp_path / "m.pt").exists()


def test_an_enrolled_detector_without_a_recorded_trunk_model_has_a_propnet_trunk():
    trunk = {"n_classes": 2, "channels": [4, 4, 4, 4, 8], "n_freq": SETTINGS.n_bins}
    assert isinstance(EnrolledDetector(trunk, 16, 31).trunk, PropNet)
    with pytest.raises(UserError, match="trunk_model must be one of propnet, streamnet"):
        EnrolledDetector(trunk, 16, 31, trunk_model="paper_cnn")
