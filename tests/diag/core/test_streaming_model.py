"""streamnet: the streamed window equals the whole window (with the head's short mean, and
without it as files from before it were written), it trains like the others, and a model file
with a tampered window, frame rate or short mean is refused with one line."""

import pytest
import torch

from diag.core.features import FeatureSettings
from diag.core.model_file import load_model, save_model
from diag.core.models import build_model, clip_probabilities
from diag.core.streaming_model import StreamNet, window_arguments
from propsim.io.errors import UserError

SETTINGS = FeatureSettings()


def streamnet(window_frames=28, recent_frames=8, **kwargs) -> StreamNet:
    torch.manual_seed(0)
    model = build_model("streamnet", n_freq=SETTINGS.n_bins, window_frames=window_frames,
                        frame_rate_hz=SETTINGS.sample_rate / SETTINGS.hop,
                        recent_frames=recent_frames, **kwargs)
    for norm in model.modules():  # statistics away from 0 and 1, so batch norm matters
        if isinstance(norm, torch.nn.BatchNorm2d):
            norm.running_mean.uniform_(-0.5, 0.5)
            norm.running_var.uniform_(0.5, 2.0)
    return model.eval()


@pytest.mark.parametrize("recent", [8, 0])
@pytest.mark.parametrize("hops", [[3] * 16, [3, 3, 3, 4] * 4, [1, 5, 2, 7, 3, 1, 4] * 3])
def test_streamed_logits_equal_the_whole_window_on_every_hop(hops, recent):
    model = streamnet(recent_frames=recent)
    x = torch.randn(1, SETTINGS.n_bins, sum(hops)) * 2
    state, end, compared = model.initial_state(), 0, 0
    with torch.no_grad():
        for k in hops:
            logits, state = model.step(x[..., end:end + k], state)
            end += k
            if end >= model.fixed_frames:
                # the window as the window path sees it: shifted by its own constant
                window = x[..., end - model.fixed_frames:end] + 1.7
                torch.testing.assert_close(logits, model(window), atol=1e-5, rtol=0)
                compared += 1
    assert compared > 6
    assert state[0].shape[-1] == model.ring_frames == model.fixed_frames - model.receptive + 1


@pytest.mark.parametrize("recent", [8, 1, 0])
def test_window_logits_pool_each_window_as_forward_does(recent):
    model = streamnet(recent_frames=recent)
    x = torch.randn(1, SETTINGS.n_bins, 60)
    starts = [0, 3, 7, 32]
    with torch.no_grad():
        many = model.window_logits(model.encode(x), starts)
        one_by_one = torch.cat([model(x[..., a:a + model.fixed_frames]) for a in starts])
    torch.testing.assert_close(many, one_by_one, atol=1e-5, rtol=0)


def test_fine_tuning_replaces_the_head_and_keeps_the_stream():
    model = streamnet()
    model.reset_head(3)
    assert model.kwargs["n_classes"] == 3
    with torch.no_grad():
        logits, _ = model.step(torch.randn(1, SETTINGS.n_bins, 30), model.initial_state())
    assert logits.shape == (1, 3)


def test_a_window_shorter_than_the_receptive_field_is_refused():
    with pytest.raises(UserError, match="window_frames must be a whole number"):
        streamnet(window_frames=4)


def test_the_short_mean_is_the_last_quarter_second_and_hears_only_the_newest_frames():
    assert window_arguments(SETTINGS, 1.0)["recent_frames"] == 8  # 0.25 s at 31.25 frames/s
    short = window_arguments(SETTINGS, 0.3)
    ring = streamnet(short["window_frames"], short["recent_frames"]).ring_frames
    assert short["recent_frames"] == ring < 8  # never past a short window's ring
    model, heard = streamnet(), []
    model.head.register_forward_hook(lambda module, inputs, out: heard.append(inputs[0][0]))
    x = torch.randn(1, SETTINGS.n_bins, model.fixed_frames)
    changed = x.clone()
    changed[..., -2:] += 3.0 * torch.randn(SETTINGS.n_bins, 2)  # as just after a break
    with torch.no_grad():
        model(x), model(changed)
    c = model.kwargs["channels"][-1]  # the head hears [whole: mean, max; recent: mean, max]
    moved = (heard[1] - heard[0]).abs()
    whole, recent = float(moved[:c].sum()), float(moved[2 * c:3 * c].sum())
    assert whole > 0 and recent == pytest.approx(whole * model.ring_frames / 8, rel=1e-3)
    with pytest.raises(UserError, match="recent_frames must be a whole number of frames from 0"):
        streamnet(recent_frames=25)


@pytest.mark.parametrize("field,value,says", [
    ("frame_rate_hz", 40.0, "model_kwargs.frame_rate_hz is 40.0"),
    ("frame_rate_hz", "fast", "model_kwargs.frame_rate_hz"),
    ("window_frames", 3, "model_kwargs.window_frames"),
    ("window_frames", 10**6, "model_kwargs.window_frames"),
    ("recent_frames", 30, "model_kwargs.recent_frames .*the ring's 24, got 30"),
    ("recent_frames", -1, "model_kwargs.recent_frames"),
    ("recent_frames", True, "model_kwargs.recent_frames"),
])
def test_a_tampered_window_frame_rate_or_short_mean_is_refused_naming_the_field(
        tmp_path, field, value, says):
    path = save_model(tmp_path / "s.pt", streamnet(), "streamnet", SETTINGS,
                      ["healthy", "faulty"])
    assert load_model(path).model.ring_frames == 24
    record = torch.load(path, weights_only=True)
    record["model_kwargs"][field] = value
    torch.save(record, path)
    with pytest.raises(UserError, match=says) as refused:
        load_model(path)
    assert str(path) in str(refused.value) and "\n" not in str(refused.value)


@pytest.mark.slow  # a training run: seconds on a busy machine
def test_it_trains_and_judges_clips_like_the_other_models(quad_a, tmp_path):
    from diag.core.data import load_datasets
    from diag.core.train import FeatureCache, TrainConfig, pretrain

    out = tmp_path / "stream.pt"
    pretrain([quad_a], out, TrainConfig(model="streamnet", epochs=1, min_epoch_clips=32,
                                        patience=1))
    loaded = load_model(out)
    assert loaded.name == "streamnet" and loaded.fixed_frames == 28
    assert loaded.model.kwargs["frame_rate_hz"] == 31.25
    specs = FeatureCache(loaded.features).specs(load_datasets([quad_a]))[:3]
    probs = clip_probabilities(loaded.model, specs)
    assert probs.shape == (3, 2) and torch.allclose(probs.sum(dim=1), torch.ones(3))
