"""The untrained model exported to ONNX once per session, in fp32 and in int8."""

import pytest


@pytest.fixture(scope="session")
def onnx_models(untrained, quad_b, tmp_path_factory):
    """(fp32 path, int8 path) of the ``untrained`` model; int8 calibrated on quad_b's clips."""
    pytest.importorskip("onnx")
    pytest.importorskip("onnxruntime")
    from diag.core.onnx_export import export_onnx

    folder = tmp_path_factory.mktemp("onnx")
    fp32 = export_onnx(untrained, folder / "untrained.onnx")
    int8 = export_onnx(untrained, folder / "untrained_int8.onnx", int8=True,
                       calibration=[quad_b / "clips"])
    return fp32, int8
