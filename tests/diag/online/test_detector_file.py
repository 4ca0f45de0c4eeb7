"""The detector file: calibrated settings travel with their model and only with it."""

import shutil

import pytest

from diag.cli import main
from diag.online.detect import StreamingDetector
from diag.online.detector_file import detector_path, read_detector_file, write_detector_file
from diag.online.rules import Cusum, KOfN

LATENCY = {"rule": "cusum", "threshold": 3.5, "drift": 0.25, "every_n_hops": 2,
           "window_s": 0.5, "flight_s": 30.0, "airframes": ["configs/quad_b.yaml"],
           "calibration": {"episodes": 40, "target_reached": True}}


@pytest.fixture
def model(untrained, tmp_path):
    return shutil.copy(untrained, tmp_path / "mine.pt")


def test_a_detector_uses_the_calibrated_rule_window_and_hops_by_default(model):
    path = write_detector_file(model, LATENCY)
    assert path == detector_path(model) and path.name == "mine.detector.json"
    detector = StreamingDetector(model)
    assert detector.rule == Cusum(3.5, drift=0.25)
    half_second = StreamingDetector(model, window_s=0.5, calibrated=False).window_s
    assert detector.every_n_hops == 2 and detector.window_s == half_second
    assert detector.calibration["calibrated_on"] == "40 calibration flights of 30 s on quad_b"


def test_explicit_settings_win_and_calibrated_false_ignores_the_file(model):
    write_detector_file(model, LATENCY)
    assert StreamingDetector(model, rule=KOfN(2, 3, 0.9)).rule == KOfN(2, 3, 0.9)
    assert StreamingDetector(model, threshold=7.0).rule == Cusum(7.0, drift=0.25)
    assert StreamingDetector(model, calibrated=False).rule == Cusum()


def test_settings_of_another_model_file_are_ignored_with_a_warning(model, untrained):
    write_detector_file(model, LATENCY)
    with open(model, "ab") as f:  # the model was retrained: its bytes changed
        f.write(b"\0")
    with pytest.warns(UserWarning, match="calibrated for another version"):
        assert read_detector_file(model) is None
    assert read_detector_file(untrained) is None  # none written: defaults, silently


def test_diag_export_carries_the_calibrated_settings_to_the_onnx(model, capsys):
    write_detector_file(model, LATENCY)
    onnx = str(model)[:-3] + ".onnx"
    assert main(["export", "--model", str(model), "--out", onnx]) == 0
    assert "calibrated for" in capsys.readouterr().out
    record = read_detector_file(onnx)
    assert record["threshold"] == 3.5 and record["calibrated_on"].endswith("for mine.pt")
    detector = StreamingDetector(onnx)
    assert detector.rule == Cusum(3.5, drift=0.25) and detector.every_n_hops == 2


def test_a_model_and_its_export_in_one_folder_keep_files_of_their_own(tmp_path):
    assert detector_path(tmp_path / "m.pt").name == "m.detector.json"
    assert detector_path(tmp_path / "m.onnx").name == "m.onnx.detector.json"
