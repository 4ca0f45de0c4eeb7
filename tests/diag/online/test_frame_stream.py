"""A streaming model in the detector: each frame encoded once, on the live path, the replay
of a flight and a watched file, gives the window-by-window path's P(faulty) on every hop."""

import numpy as np
import pytest
import soundfile as sf
import torch
from signals import FS, flight_like

from diag.core.features import FeatureSettings
from diag.core.model_file import save_model
from diag.core.models import build_model
from diag.online.detect import StreamingDetector, hop_probabilities
from diag.online.recording import hop_decisions, open_recording
from diag.online.replay import flight_probabilities
from diag.online.rules import Cusum

SETTINGS = FeatureSettings()


@pytest.fixture(scope="module")
def stream_model(tmp_path_factory):
    """An untrained streamnet as training builds it, whose batch norms are not the identity."""
    torch.manual_seed(1)
    model = build_model("streamnet", n_freq=SETTINGS.n_bins, window_frames=28,
                        frame_rate_hz=SETTINGS.sample_rate / SETTINGS.hop, recent_frames=8)
    for norm in model.modules():
        if isinstance(norm, torch.nn.BatchNorm2d):
            norm.running_mean.uniform_(-0.5, 0.5)
            norm.running_var.uniform_(0.5, 2.0)
    out = tmp_path_factory.mktemp("stream") / "stream.pt"
    return save_model(out, model.eval(), "streamnet", SETTINGS, ["healthy", "faulty"])


def window_path(detector, x, hop):
    """P(faulty) per hop from the ring's whole windows (``window_probabilities``)."""
    return hop_probabilities(detector, x, hop)


@pytest.mark.parametrize("hop,every", [(1600, 1), (1536, 1), (1600, 3)])
def test_the_live_stream_gives_the_window_paths_probability_on_every_hop(stream_model, hop,
                                                                         every):
    detector = StreamingDetector(stream_model, every_n_hops=every, calibrated=False)
    assert detector.stream is not None
    x = flight_like(4.0)
    expected = window_path(detector, x, hop)
    detector.reset()
    live = np.full(len(expected), np.nan)
    for i, end in enumerate(range(hop, len(x) + 1, hop)):
        decision = detector.update(x[end - hop:end])
        if detector.ring.full and (detector._full_hops - 1) % every == 0:
            live[i] = decision.p_faulty
    assert np.isfinite(expected).sum() > 5
    np.testing.assert_allclose(live, expected, atol=1e-5, equal_nan=True)


def test_the_replay_encodes_the_flight_once_and_agrees_with_the_window_path(stream_model):
    detector = StreamingDetector(stream_model, every_n_hops=2, calibrated=False)
    x = flight_like(5.0, seed=3)
    expected = window_path(detector, x, 1600)
    replayed = flight_probabilities(detector, x, 1600)
    assert np.array_equal(np.isnan(replayed), np.isnan(expected))
    np.testing.assert_allclose(replayed, expected, atol=1e-5, equal_nan=True)


def test_a_watched_file_in_blocks_agrees_with_the_window_path(stream_model, tmp_path):
    detector = StreamingDetector(stream_model, rule=Cusum(1e6), calibrated=False)
    x = flight_like(6.0, seed=4)
    sf.write(tmp_path / "f.wav", x, FS, subtype="FLOAT")
    expected = window_path(detector, x, 1600)
    recording = open_recording(tmp_path / "f.wav", detector, block=5000)  # windows span blocks
    watched = np.array([p for _, p, _, _ in hop_decisions(detector, recording, 1600)])
    np.testing.assert_allclose(watched, expected[:len(watched)], atol=1e-5, equal_nan=True)
    assert len(watched) == len(expected)
