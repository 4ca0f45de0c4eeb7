"""The streaming detector: decision rules on scripted sequences, incremental frames, the policy."""

import math

import gymnasium
import numpy as np
import pytest
import soundfile as sf
import torch

import diag  # noqa: F401  (registers diag/PropFault-v0)
from diag.core.features import FeatureSettings, spectrogram
from diag.core.model_file import load_model, save_model
from diag.core.models import build_model
from diag.online.detect import FrameRing, StreamingDetector, hop_probabilities
from diag.online.rules import Cusum, KOfN, log_odds, make_rule, replay
from propsim.io.errors import UserError
from tests.diag.online.signals import FS, flight_like


def p_of(logit):
    """The probability whose log-odds are ``logit``."""
    return 1.0 / (1.0 + math.exp(-logit))


def online(rule, ps):
    rule.reset()
    return [rule.update(p) for p in ps]


# ---- decision rules ----

def test_k_of_n_fires_at_the_kth_high_value_inside_the_window():
    rule = KOfN(k=2, n=3, threshold=0.5)
    # highs at 0, 3 and 5: 0 and 3 are 4 hops apart (outside n=3), 3 and 5 are inside.
    decisions = online(rule, [0.9, 0.1, 0.1, 0.9, 0.1, 0.9, 0.1])
    assert [d[0] for d in decisions] == [1, 1, 1, 1, 1, 2, 1]
    assert [d[1] for d in decisions] == [False] * 5 + [True, False]
    assert rule.first_alarm([0.9, 0.1, 0.1, 0.9, 0.1, 0.9]) == 5


def test_k_of_n_threshold_is_inclusive_and_k_equal_n_needs_a_run():
    assert online(KOfN(1, 1, 0.7), [0.7])[0][1] is True
    rule = KOfN(k=3, n=3, threshold=0.8)
    assert rule.first_alarm([0.9, 0.9, 0.1, 0.9, 0.9, 0.85, 0.1]) == 5


def test_cusum_accumulates_log_odds_floors_at_zero_and_fires_at_threshold():
    rule = Cusum(threshold=5.0, drift=0.0)
    ps = [p_of(x) for x in (2.0, 2.0, -10.0, 3.0, 1.9, 0.2)]
    stats = [s for s, _ in online(rule, ps)]
    np.testing.assert_allclose(stats, [2.0, 4.0, 0.0, 3.0, 4.9, 5.1], atol=1e-9)
    assert [a for _, a in online(rule, ps)] == [False] * 5 + [True]
    # without the floor the -10 would still weigh: 2, 4, -6, -3, -1.1, -0.9 never fires
    assert rule.first_alarm(ps) == 5


def test_cusum_drift_is_subtracted_and_reset_forgets():
    rule = Cusum(threshold=1.0, drift=1.0)
    assert [s for s, _ in online(rule, [p_of(1.0)] * 5)] == pytest.approx([0.0] * 5, abs=1e-9)
    rule = Cusum(threshold=3.0)
    rule.update(p_of(2.5))
    rule.reset()
    assert rule.update(p_of(2.5)) == (pytest.approx(2.5), False)


def test_log_odds_are_bounded_so_one_saturated_hop_cannot_decide():
    assert log_odds(1.0) == pytest.approx(-log_odds(0.0)) == pytest.approx(13.8155, abs=1e-3)
    assert Cusum(threshold=20.0).first_alarm([1.0]) is None
    assert Cusum(threshold=20.0).first_alarm([1.0, 1.0]) == 1


@pytest.mark.parametrize("rule", [KOfN(3, 5, 0.6), KOfN(1, 4, 0.9),
                                  Cusum(8.0, 0.5), Cusum(2.0, -1.0)])
def test_offline_replay_equals_the_online_rule(rule):
    rng = np.random.default_rng(0)
    for _ in range(30):
        ps = rng.beta(0.6, 0.6, size=int(rng.integers(1, 60)))
        decisions = online(rule, ps)
        np.testing.assert_allclose(rule.statistics(ps), [d[0] for d in decisions], atol=1e-9)
        fired = [i for i, d in enumerate(decisions) if d[1]]
        assert rule.first_alarm(ps) == (fired[0] if fired else None)


def test_replay_skips_unjudged_hops_and_maps_back():
    rule = KOfN(2, 2, 0.5)
    assert replay(rule, [np.nan, np.nan, 0.9, np.nan, 0.9, 0.1]) == 4
    assert replay(rule, [np.nan, 0.1]) is None


@pytest.mark.parametrize("make,message", [
    (lambda: KOfN(4, 3), "1 <= k <= n"), (lambda: KOfN(1, 2, 1.5), "probability"),
    (lambda: Cusum(0.0), "threshold"), (lambda: Cusum(1.0, float("nan")), "drift"),
    (lambda: make_rule("sprt"), "unknown decision rule")])
def test_bad_rule_settings_raise_user_error(make, message):
    with pytest.raises(UserError, match=message):
        make()


# ---- incremental frames ----

# eps = 1: so large that the window's RMS (the unit-RMS scaling before the log) shows in every
# bin; with the default eps the mean removal cancels it almost exactly.
@pytest.mark.parametrize("settings", [FeatureSettings(), FeatureSettings(scale="log", n_mels=64),
                                      FeatureSettings(eps=1.0)])
@pytest.mark.parametrize("hop", [1600, 777, 5000])
def test_incremental_frames_equal_the_spectrogram_of_the_window(settings, hop):
    size = settings.frames_for_seconds(1.0)
    span = settings.n_fft + (size - 1) * settings.hop
    x = flight_like(2.5)
    ring, checked = FrameRing(settings, size), 0
    for end in range(hop, len(x) + 1, hop):
        ring.push(x[end - hop:end])
        if not ring.full:
            continue
        # the frames so far end at the last sample a whole frame covers
        last_end = settings.n_fft + (settings.frames(end) - 1) * settings.hop
        expected = spectrogram(x[last_end - span:last_end], settings)
        torch.testing.assert_close(ring.spectrogram(), expected, atol=1e-3, rtol=0)  # 0.01 dB
        checked += 1
    assert checked >= 3


# ---- the detector ----

@pytest.fixture(scope="module")
def model_path(tmp_path_factory):
    """An untrained propnet in a real model file: enough for plumbing, not for accuracy."""
    torch.manual_seed(0)
    features = FeatureSettings()
    path = tmp_path_factory.mktemp("detect") / "propnet.pt"
    return save_model(path, build_model("propnet", n_freq=features.n_bins), "propnet", features,
                      ["healthy", "faulty"], {"window_s": 1.0})


def test_update_gives_nan_until_the_window_fills_then_probabilities(model_path):
    detector = StreamingDetector(model_path)
    x = flight_like(2.0)
    decisions = [detector.update(x[i:i + 1600]) for i in range(0, len(x), 1600)]
    assert detector.window_samples == 2048 + 27 * 512 and detector.n_frames == 28
    assert all(math.isnan(d.p_faulty) and not d.alarm for d in decisions[:9])  # 9 hops < 15872
    assert all(0.0 <= d.p_faulty <= 1.0 for d in decisions[9:])
    # batched offline probabilities are the same numbers as the online ones
    offline = hop_probabilities(detector, x, 1600)
    np.testing.assert_allclose(offline, [d.p_faulty for d in decisions], atol=1e-5)


def test_every_n_hops_judges_every_nth_hop_online_and_offline(model_path):
    detector = StreamingDetector(model_path, every_n_hops=3, rule=KOfN(1, 1, 1e-9))
    x = flight_like(3.0)
    online_p = [detector.update(x[i:i + 1600]).p_faulty for i in range(0, len(x), 1600)]
    offline = hop_probabilities(detector, x, 1600)
    judged = np.flatnonzero(~np.isnan(offline))
    assert list(judged) == list(range(9, 30, 3))
    np.testing.assert_allclose(np.asarray(online_p)[judged], offline[judged], atol=1e-5)


def test_the_detector_is_a_policy_for_the_env(model_path):
    env = gymnasium.make("diag/PropFault-v0", airframes=["quad_b"], flight_s=3.0)
    # a threshold every probability reaches: alarm on the first judged hop, when the window fills
    always = StreamingDetector(model_path, rule=KOfN(1, 1, threshold=1e-9))
    obs, info = env.reset(seed=3)
    terminated = False
    while not terminated:
        obs, _, terminated, _, info = env.step(always(obs))
    assert info["alarm_s"] == pytest.approx(1.0)
    # a threshold nothing reaches: never an alarm; reset makes the same detector reusable
    always.threshold = 1.0
    always.reset()
    obs, info = env.reset(seed=3)
    terminated = False
    while not terminated:
        obs, _, terminated, _, info = env.step(always(obs))
    assert info["alarm_s"] is None and info["outcome"] in ("missed", "correct_rejection")


def test_run_file_reports_the_alarm_time(model_path, tmp_path):
    wav = tmp_path / "flight.wav"
    sf.write(wav, flight_like(2.0), FS, subtype="FLOAT")
    assert StreamingDetector(model_path, rule=KOfN(2, 2, 1e-9)).run_file(wav) == pytest.approx(1.1)
    assert StreamingDetector(model_path, threshold=1e6).run_file(wav) is None


def test_threshold_is_exposed_and_validated(model_path):
    detector = StreamingDetector(model_path, rule=Cusum(5.0, drift=0.5), threshold=7.0)
    assert detector.threshold == 7.0 and detector.rule.drift == 0.5
    with pytest.raises(UserError, match="threshold"):
        detector.threshold = -1.0


def test_bad_inputs_raise_user_errors(model_path, tmp_path):
    not_a_model = tmp_path / "notes.pt"
    not_a_model.write_text("hello")
    with pytest.raises(UserError, match="not a propdiag model file"):
        StreamingDetector(not_a_model)
    with pytest.raises(UserError, match="shorter than one STFT frame"):
        StreamingDetector(model_path, window_s=0.05)
    detector = StreamingDetector(model_path, window_s=0.5)
    with pytest.raises(UserError, match="longer than the detector's window"):
        detector.update(np.zeros(9000, np.float32))
    with pytest.raises(UserError, match="every_n_hops"):
        StreamingDetector(model_path, every_n_hops=0)


def test_an_order_tracked_model_is_refused_in_one_line(tmp_path):
    features = FeatureSettings(order_bpf_hz=128.0)
    path = save_model(tmp_path / "orders.pt", build_model("propnet", n_freq=features.n_bins),
                      "propnet", features, ["healthy", "faulty"])
    with pytest.raises(UserError, match="order-tracked") as info:
        StreamingDetector(path)
    assert "\n" not in str(info.value)


def test_paper_cnn_window_is_its_fixed_input(tmp_path):
    features = FeatureSettings()
    path = save_model(tmp_path / "cnn.pt", build_model("paper_cnn", n_freq=features.n_bins,
                                                       n_frames=28), "paper_cnn", features,
                      ["healthy", "faulty"], {"window_s": 1.0})
    detector = StreamingDetector(load_model(path))
    assert detector.n_frames == 28
    x = flight_like(1.5)
    assert 0.0 <= detector.update(x[:15872]).p_faulty <= 1.0
    with pytest.raises(UserError, match="exactly 28 frames"):
        StreamingDetector(path, window_s=2.0)


def test_run_file_refuses_a_file_shorter_than_the_window(model_path, tmp_path):
    wav = tmp_path / "short.wav"
    sf.write(wav, flight_like(0.5), FS, subtype="FLOAT")
    with pytest.raises(UserError, match="shorter than the detector's window"):
        StreamingDetector(model_path).run_file(wav)


@pytest.mark.slow
def test_run_file_in_blocks_at_another_rate_matches_hop_by_hop(model_path, tmp_path):
    from diag.online.detect import first_alarm_s
    from propsim.io.audio import read_audio, resample

    wav = tmp_path / "flight48k.wav"
    sf.write(wav, np.repeat(flight_like(2.5), 3), 48000, subtype="FLOAT")
    samples = resample(read_audio(wav)[0], 48000, FS)
    for rule in (KOfN(3, 3, 1e-9), KOfN(2, 2, 0.5), Cusum(1e6)):
        detector = StreamingDetector(model_path, rule=rule)
        for block in (None, 7000):  # whole, then many blocks with hops across their joins
            assert detector.run_file(wav, block=block) == first_alarm_s(detector, samples)
