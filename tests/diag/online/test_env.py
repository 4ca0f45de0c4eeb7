"""PropFault-v0: the Gymnasium contract, determinism, pickling, outcomes, rendering, bad
settings."""

import math
import pickle
import warnings

import gymnasium
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env

import diag  # noqa: F401  (registers diag/PropFault-v0)
from diag.online.env import INFO_KEYS, PAST_KEYS, PropFaultEnv
from diag.online.flight import FlightSettings, draw_flight
from diag.online.localise import rpm_per_hop
from diag.online.wrappers import SpectrogramObservation
from propsim.io.errors import UserError

FLIGHT_S = 4.0  # short flights keep the suite fast (a 4 s render takes ~20 ms)


def make(**kwargs) -> PropFaultEnv:
    return PropFaultEnv(**{"flight_s": FLIGHT_S, **kwargs})


def run(env, policy, seed=None):
    """One episode: observations, the last info, rewards, and how it ended."""
    obs, info = env.reset(seed=seed)
    observations, rewards = [obs], []
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(info))
        observations.append(obs)
        rewards.append(reward)
        if terminated or truncated:
            return observations, info, rewards, (terminated, truncated)


def never(info):
    return 0


def alarm_at(t_s):
    return lambda info: int(info["t_s"] >= t_s - 1e-9)


def known_onset(**kwargs) -> PropFaultEnv:
    """Every flight breaks at exactly 2.0 s."""
    return make(fault_probability=1.0, onset_window=(0.5, 0.5), **kwargs)


@pytest.mark.slow
def test_check_env_passes_unwrapped_and_made():
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # gymnasium's checker warns rather than fails
        made = gymnasium.make("diag/PropFault-v0", flight_s=FLIGHT_S)
        check_env(made.unwrapped)  # has a spec: also remakes it with render_mode="rgb_array"
        warnings.filterwarnings("ignore", ".*Not able to test alternative render modes")
        check_env(make(render_mode="rgb_array"))
    assert isinstance(made.unwrapped, PropFaultEnv)


def test_same_seed_same_episode_different_seed_differs():
    a_obs, a_info, a_rew, _ = run(make(), alarm_at(3.0), seed=7)
    b_obs, b_info, b_rew, _ = run(make(), alarm_at(3.0), seed=7)
    assert len(a_obs) == len(b_obs) and all(np.array_equal(x, y) for x, y in zip(a_obs, b_obs))
    assert a_info == b_info and a_rew == b_rew
    c_obs, _, _, _ = run(make(), alarm_at(3.0), seed=8)
    assert not np.array_equal(a_obs[0], c_obs[0])


def test_pickled_env_continues_identically():
    env = make()
    env.reset(seed=3)
    for _ in range(5):
        env.step(0)
    copy = pickle.loads(pickle.dumps(env))
    for _ in range(10):
        a, b = env.step(0), copy.step(0)
        assert np.array_equal(a[0], b[0]) and a[1:] == b[1:]
    # the generator state travelled too: the next flight is the same one
    assert np.array_equal(env.reset()[0], copy.reset()[0])


def test_alarm_after_onset_is_true_alarm_with_its_delay():
    env = known_onset(delay_tau_s=0.5)
    _, info, rewards, ended = run(env, alarm_at(2.5), seed=1)
    assert ended == (True, False)
    assert info["outcome"] == "true_alarm" and info["fault_onset_s"] == 2.0
    assert info["alarm_s"] == pytest.approx(2.5) and info["delay_s"] == pytest.approx(0.5)
    assert rewards[-1] == pytest.approx(math.exp(-0.5 / 0.5)) and sum(rewards[:-1]) == 0


def test_alarm_before_onset_is_false_alarm():
    _, info, rewards, ended = run(known_onset(penalty_false_alarm=2.0), alarm_at(1.0), seed=1)
    assert ended == (True, False)
    assert info["outcome"] == "false_alarm" and info["alarm_s"] == pytest.approx(1.0)
    assert info["delay_s"] is None and rewards[-1] == -2.0


def test_alarm_at_the_onset_instant_is_false_alarm():
    # the hop ending at 2.0 s holds no broken audio yet
    _, info, _, _ = run(known_onset(), alarm_at(2.0), seed=1)
    assert info["outcome"] == "false_alarm"


def test_never_alarming_on_a_break_is_missed():
    env = known_onset(penalty_missed=3.0)
    obs, info, rewards, ended = run(env, never, seed=1)
    assert ended == (True, False) and info["outcome"] == "missed"
    assert info["t_s"] == pytest.approx(FLIGHT_S) and len(rewards) == env.hops_per_flight
    assert rewards[-1] == -3.0 and info["alarm_s"] is None and info["delay_s"] is None


def test_healthy_flight_left_alone_is_correct_rejection():
    _, info, rewards, _ = run(make(fault_probability=0.0, reward_correct_rejection=0.5), never,
                              seed=2)
    assert info["outcome"] == "correct_rejection" and rewards[-1] == 0.5
    assert info["fault_onset_s"] is None and info["faulty_rotor"] is None
    assert info["condition"] == "healthy"


def test_time_budget_truncates_with_outcome_pending():
    _, info, rewards, ended = run(make(max_steps=3), never, seed=0)
    assert ended == (False, True) and info["outcome"] == "pending" and rewards == [0.0] * 3


def test_info_holds_no_future_until_the_episode_ends():
    env = known_onset()
    _, info = env.reset(seed=0)
    during = [info] + [env.step(0)[4] for _ in range(25)]  # 2.6 s: past the break at 2.0 s
    assert all(tuple(i) == PAST_KEYS for i in during)  # no onset, condition or rotor to peek at
    assert tuple(env.step(1)[4]) == INFO_KEYS  # the alarm ends it: now the answer is shown
    truncated = make(max_steps=2)
    truncated.reset(seed=0)
    truncated.step(0)
    assert tuple(truncated.step(0)[4]) == INFO_KEYS  # truncation ends it too


def test_info_carries_each_rotors_rpm_and_the_broken_one_speeds_up():
    # The ESC log a localiser reads: one row per hop heard, the same rows diag latency's
    # replay uses (localise.rpm_per_hop), and the broken rotor spins faster after the break.
    env = known_onset()
    _, info = env.reset(seed=0)
    rows = [info["rotor_rpm"]]
    rows += [env.step(0)[4]["rotor_rpm"] for _ in range(env.hops_per_flight - 1)]
    log = np.array(rows, np.float32)
    assert log.shape == (env.hops_per_flight, len(env.unwrapped.flight.recipe["rotors"]))
    np.testing.assert_array_equal(log, rpm_per_hop(env.unwrapped.flight.recipe, env.hop_samples))
    rotor = env.unwrapped.flight.faulty_rotor
    relative = log / np.median(log, axis=1, keepdims=True)
    before, after = relative[5:18, rotor].mean(), relative[-10:, rotor].mean()  # break at 2.0 s
    assert after > before * 1.04  # quad_a's prop_a or prop_b: +6% or more
    assert np.argmax(relative[-10:].mean(axis=0)) == rotor


def test_reveal_future_shows_the_answer_from_reset():
    _, info = known_onset(reveal_future=True).reset(seed=0)
    assert tuple(info) == INFO_KEYS and info["fault_onset_s"] == 2.0


def test_observations_are_copies_inside_the_box():
    env = make()
    obs, _ = env.reset(seed=0)
    assert obs.dtype == np.float32 and env.observation_space.contains(obs)
    before = env.flight.samples[: len(obs)].copy()
    obs[:] = 5.0
    assert np.array_equal(env.flight.samples[: len(obs)], before)
    assert not np.shares_memory(env.step(0)[0], env.flight.samples)


def test_flight_rerenders_from_its_recipe_and_uses_the_whole_profile():
    from propsim.physics.synth import render
    flight = draw_flight(FlightSettings(flight_s=FLIGHT_S, fault_probability=1.0),
                         np.random.default_rng(0))
    assert np.array_equal(render(flight.recipe), flight.samples)
    assert flight.condition in ("prop_a", "prop_b") and flight.faulty_rotor is not None
    assert 0.2 * FLIGHT_S <= flight.onset_s <= 0.8 * FLIGHT_S


def test_rgb_render_marks_onset_and_alarm():
    env = known_onset(render_mode="rgb_array")
    run(env, alarm_at(3.0), seed=0)
    image = env.render()
    assert image.dtype == np.uint8 and image.ndim == 3 and image.shape[2] == 3
    cols = image.shape[1]
    assert (image[:, int(2.0 / FLIGHT_S * cols)] == (0, 255, 255)).all()  # onset
    assert (image[:, int(3.0 / FLIGHT_S * cols)] == (255, 40, 40)).all()  # alarm
    assert image[:, -5].max() == 0  # not flown yet: black
    assert make().render() is None  # no render mode, nothing drawn


def test_default_airframes_resolve_from_another_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert make().reset(seed=0)[1]["airframe"] in ("quad_a", "quad_b")


@pytest.mark.parametrize("kwargs, message", [
    ({"hop_s": 5.0}, "longer than the flight"),
    ({"airframes": ["no_such_frame"]}, "no_such_frame.*nor a built-in airframe"),
    ({"fault_probability": 1.5}, "fault_probability"),
    ({"fault_probability": -0.1}, "fault_probability"),
    ({"onset_window": (0.5, 1.0)}, "onset_window"),
    ({"conditions": ("healthy",)}, "conditions"),
    ({"delay_tau_s": 0.0}, "delay_tau_s"),
    ({"max_steps": 0}, "max_steps"),
    ({"render_mode": "human"}, "render_mode"),
])
def test_bad_settings_raise_user_error(kwargs, message):
    with pytest.raises(UserError, match=message):
        make(**kwargs)


def test_spectrogram_wrapper_frames_match_one_stft_of_the_stream():
    env = SpectrogramObservation(make(), n_fft=512, frame_hop=160)
    obs, _ = env.reset(seed=4)
    for _ in range(3):
        obs = env.step(0)[0]
    assert obs.shape == env.observation_space.shape == (10, 257)
    assert obs.dtype == np.float32 and env.observation_space.contains(obs)
    # the same frames as one STFT over silence-then-the-whole-stream so far
    audio = np.concatenate([np.zeros(512 - 160), env.unwrapped.audio_so_far()])
    spec = torch.stft(torch.from_numpy(audio), 512, hop_length=160, center=False,
                      window=torch.hann_window(512, dtype=torch.float64), return_complex=True)
    expected = 10 * np.log10(spec.abs().square().T.numpy()[-10:] + 1e-10)
    np.testing.assert_allclose(obs, expected, rtol=1e-5, atol=1e-3)
    assert pickle.loads(pickle.dumps(env)).step(0)[0].shape == (10, 257)


def test_spectrogram_wrapper_rejects_frames_that_do_not_tile_the_hop():
    with pytest.raises(UserError, match="frame_hop"):
        SpectrogramObservation(make(), frame_hop=300)
