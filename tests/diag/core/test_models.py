import pytest
import torch

from diag.core.features import FeatureSettings
from diag.core.models import build_model, clip_probabilities, clip_windows, count_parameters
from propsim.io.errors import UserError

N_FREQ = FeatureSettings().n_bins


@pytest.mark.parametrize("frames", [1, 7, 28, 63, 188])
def test_propnet_takes_any_clip_length(frames):
    model = build_model("propnet", n_freq=N_FREQ).eval()
    assert model(torch.randn(3, N_FREQ, frames)).shape == (3, 2)


def test_propnet_is_small_and_takes_other_band_sizes():
    model = build_model("propnet", n_classes=3).eval()
    assert count_parameters(model) < 500_000
    assert model(torch.randn(2, 96, 40)).shape == (2, 3)


def test_paper_cnn_has_a_fixed_input_and_one_conv_layer():
    model = build_model("paper_cnn", n_freq=N_FREQ, n_frames=28).eval()
    assert model(torch.randn(4, N_FREQ, 28)).shape == (4, 2)
    assert sum(isinstance(m, torch.nn.Conv2d) for m in model.modules()) == 1
    with pytest.raises(ValueError, match="paper_cnn takes"):
        model(torch.randn(4, N_FREQ, 30))


def test_paper_cnn_judges_a_long_clip_by_its_windows():
    model = build_model("paper_cnn", n_freq=N_FREQ, n_frames=28).eval()
    # starts 0,14,28,42
    assert clip_windows(model, torch.randn(N_FREQ, 70)).shape == (4, N_FREQ, 28)
    probs = clip_probabilities(model, [torch.randn(N_FREQ, 70), torch.randn(N_FREQ, 28)])
    assert probs.shape == (2, 2)
    torch.testing.assert_close(probs.sum(dim=1), torch.ones(2))
    with pytest.raises(UserError, match="needs windows of 28 frames"):
        clip_windows(model, torch.randn(N_FREQ, 20))


def test_propnet_clip_probabilities_match_a_direct_forward():
    torch.manual_seed(0)
    model = build_model("propnet").eval()
    specs = [torch.randn(N_FREQ, 30), torch.randn(N_FREQ, 50), torch.randn(N_FREQ, 30)]
    probs = clip_probabilities(model, specs)
    with torch.no_grad():
        direct = model(specs[1].unsqueeze(0)).softmax(1)[0]
    torch.testing.assert_close(probs[1], direct)


@pytest.mark.parametrize("name,kwargs",
                         [("propnet", {}), ("paper_cnn", dict(n_freq=N_FREQ, n_frames=28))])
def test_head_is_replaceable(name, kwargs):
    model = build_model(name, **kwargs)
    body = {k: v.clone() for k, v in model.state_dict().items() if not k.startswith("head")}
    model.reset_head(3)
    assert model.kwargs["n_classes"] == 3
    assert model.eval()(torch.randn(2, N_FREQ, 28)).shape == (2, 3)
    assert all(torch.equal(v, model.state_dict()[k]) for k, v in body.items())


def test_unknown_model_or_arguments():
    with pytest.raises(UserError, match="unknown model"):
        build_model("resnet")
    with pytest.raises(UserError, match="bad arguments"):
        build_model("paper_cnn", n_freq=10)


def test_every_architecture_the_command_line_offers_is_one_it_can_build():
    from diag.core.architectures import TRAINABLE
    from diag.core.models import MODELS, window_arguments

    assert set(TRAINABLE) == set(MODELS) - {"enrolled"}  # diag enroll builds that one
    settings = FeatureSettings()
    for name in TRAINABLE:
        model = build_model(name, n_freq=N_FREQ, **window_arguments(name, settings, 1.0)).eval()
        assert model(torch.randn(1, N_FREQ, settings.frames_for_seconds(1.0))).shape == (1, 2)
