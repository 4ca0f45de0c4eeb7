import pytest
import torch

from diag.core.evaluate import predict
from diag.core.features import FeatureSettings
from diag.core.model_file import FORMAT, check_features, load_model, save_model
from diag.core.models import build_model
from propsim.io.errors import UserError


def _saved(tmp_path, name="propnet", **kwargs):
    torch.manual_seed(0)
    model = build_model(name, **kwargs).eval()
    path = save_model(tmp_path / "m.pt", model, name, FeatureSettings(), ["healthy", "faulty"],
                      {"epochs": 1}, {"val_accuracy": 0.5})
    return path, model


@pytest.mark.slow
def test_round_trip_gives_the_same_outputs(tmp_path):
    path, model = _saved(tmp_path)
    loaded = load_model(path)
    x = torch.randn(2, FeatureSettings().n_bins, 40)
    with torch.no_grad():
        torch.testing.assert_close(loaded.model(x), model(x), rtol=0, atol=0)
    assert loaded.classes == ["healthy", "faulty"] and loaded.features == FeatureSettings()
    assert loaded.train_config == {"epochs": 1} and loaded.metrics == {"val_accuracy": 0.5}


def test_the_file_is_plain_types_and_tensors(tmp_path):
    path, _ = _saved(tmp_path, "paper_cnn", n_freq=FeatureSettings().n_bins, n_frames=28)
    record = torch.load(path, weights_only=True)
    assert record["format"] == FORMAT and record["model"] == "paper_cnn"
    assert set(record) >= {"state_dict", "model_kwargs", "features", "classes", "train_config",
                           "metrics", "version"}
    assert not list(tmp_path.glob(".*part"))  # no temporary file left beside it


@pytest.mark.slow
def test_same_predictions_after_load_of_a_trained_model(pretrained, quad_a_heldout):
    path, _ = pretrained
    files = sorted((quad_a_heldout / "clips").glob("*.wav"))[:4]
    assert predict(path, files) == predict(load_model(path), files)


@pytest.mark.parametrize("content", [b"", b"not a model at all", None])
def test_refuses_a_file_that_is_not_ours(tmp_path, content):
    path = tmp_path / "other.pt"
    if content is None:
        torch.save({"weights": torch.zeros(3)}, path)  # a torch file, but not a propdiag model
    else:
        path.write_bytes(content)
    with pytest.raises(UserError, match="other.pt: not a propdiag model file"):
        load_model(path)


def test_missing_model_file(tmp_path):
    with pytest.raises(UserError, match="no such model file"):
        load_model(tmp_path / "absent.pt")


def test_refuses_mismatched_features(tmp_path):
    path, _ = _saved(tmp_path)
    with pytest.raises(UserError, match="n_fft 2048 \\(model\\) vs 1024"):
        load_model(path, FeatureSettings(n_fft=1024))
    check_features(FeatureSettings(), FeatureSettings())  # equal: no error


def test_refuses_weights_that_do_not_fit_the_features(tmp_path):
    model = build_model("paper_cnn", n_freq=FeatureSettings().n_bins, n_frames=28)
    path = save_model(tmp_path / "m.pt", model, "paper_cnn", FeatureSettings(fmax_hz=2000.0),
                      ["healthy", "faulty"])
    with pytest.raises(UserError, match="takes 510 frequency rows, but its feature settings give"):
        load_model(path)


def test_cannot_write_into_a_missing_folder(tmp_path):
    with pytest.raises(UserError, match="does not exist"):
        save_model(tmp_path / "no" / "m.pt", build_model("propnet"), "propnet",
                   FeatureSettings(), ["healthy", "faulty"])


@pytest.mark.parametrize("argv", [
    ["latency", "--airframe", "quad_a", "--episodes", "1"],
    ["evaluate", "--data", "."],
    ["export", "--out", "again.onnx"],
])
def test_commands_that_need_the_pt_name_it_for_an_onnx(tmp_path, capsys, argv):
    from diag.cli import main

    exported = tmp_path / "m.onnx"
    exported.write_bytes(b"an exported graph")  # refused by its name, before it is read
    assert main(argv[:1] + ["--model", str(exported)] + argv[1:]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "m.onnx: an ONNX model" in err and ".pt model file" in err
