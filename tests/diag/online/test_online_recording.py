"""A recording through the detector: read in blocks, the same P(faulty) and alarms as whole."""

import numpy as np
import pytest
import soundfile as sf
import torch

from diag.core.features import FeatureSettings
from diag.core.model_file import save_model
from diag.core.models import build_model
from diag.online.detect import StreamingDetector, hop_probabilities
from diag.online.recording import hop_decisions, recording_samples, watchable
from diag.online.rules import Cusum, KOfN
from propsim.io.errors import UserError
from tests.diag.online.signals import flight_like

FS = 16000


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    """Untrained propnet and paper_cnn model files (the plumbing does not depend on weights)."""
    features, root = FeatureSettings(), tmp_path_factory.mktemp("recording")
    torch.manual_seed(0)
    propnet = save_model(root / "propnet.pt", build_model("propnet", n_freq=features.n_bins),
                         "propnet", features, ["healthy", "faulty"], {"window_s": 1.0})
    cnn = build_model("paper_cnn", n_freq=features.n_bins, n_frames=28)
    paper = save_model(root / "paper.pt", cnn, "paper_cnn", features, ["healthy", "faulty"],
                       {"window_s": 1.0})
    return {"propnet": propnet, "paper_cnn": paper}


@pytest.fixture(scope="module")
def flight48k(tmp_path_factory):
    """4 s at 48 kHz: resampled in blocks, it spans many of them."""
    path = tmp_path_factory.mktemp("flight") / "flight48k.wav"
    sf.write(path, np.repeat(flight_like(4.0, seed=1), 3), 48000, subtype="FLOAT")
    return path


def decisions(detector, path, hop_s, block):
    recording, hop = watchable(path, detector, hop_s, block)
    return np.array(list(hop_decisions(detector, recording, hop)), dtype=float)


@pytest.mark.parametrize("name", ["propnet", "paper_cnn"])
@pytest.mark.parametrize("every", [1, pytest.param(2, marks=pytest.mark.slow)])
def test_blocks_give_the_whole_files_probabilities_and_todays(models, flight48k, name, every):
    detector = StreamingDetector(models[name], rule=Cusum(1e6), every_n_hops=every)
    whole = decisions(detector, flight48k, 0.1, None)
    blocked = decisions(detector, flight48k, 0.1, 7001)  # hops and windows across many joins
    np.testing.assert_array_equal(blocked[:, 0], whole[:, 0])  # the same hops
    np.testing.assert_allclose(blocked[:, 1:3], whole[:, 1:3], atol=1e-5, equal_nan=True)
    # today's hop-by-hop ring, the online detector's own frames
    ring = hop_probabilities(detector, recording_samples(flight48k, detector), 1600)
    np.testing.assert_allclose(whole[:, 1], ring, atol=1e-5, equal_nan=True)
    assert np.isfinite(whole[:, 1]).sum() == (len(ring) - 9 + every - 1) // every


@pytest.mark.parametrize("rule, fires", [(KOfN(3, 3, 1e-9), True), (KOfN(2, 2, 0.5), None),
                                         (Cusum(0.5), None), (Cusum(1e6), False)])
def test_blocks_raise_the_same_alarm_and_stop_there(models, flight48k, rule, fires):
    detector = StreamingDetector(models["propnet"], rule=rule)
    whole = decisions(detector, flight48k, 0.1, None)
    blocked = decisions(detector, flight48k, 0.1, 5000)
    assert len(blocked) == len(whole) and blocked[-1, 3] == whole[-1, 3]
    assert fires is None or bool(whole[-1, 3]) == fires
    assert blocked[:-1, 3].sum() == 0  # nothing is decided after the alarm


def test_blocks_refuse_what_a_whole_read_refuses(models, tmp_path):
    detector = StreamingDetector(models["propnet"])
    noise = tmp_path / "noise.wav"
    sf.write(noise, 0.1 * np.random.default_rng(0).standard_normal(3 * FS), FS)
    for block in (None, 4000):
        with pytest.raises(UserError, match="no rotor heard"):
            watchable(noise, detector, 0.1, block)
    short = tmp_path / "short.wav"
    sf.write(short, flight_like(0.5), FS)
    for block in (None, 4000):
        with pytest.raises(UserError, match="shorter than the detector's window"):
            watchable(short, detector, 0.1, block)
