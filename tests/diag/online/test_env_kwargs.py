"""PropFault-v0's keywords given as text, NaN, infinity or the wrong shape are one UserError
naming the keyword, never a traceback from deep inside (issue 25, the env kwargs)."""

import math

import gymnasium
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import diag  # noqa: F401  (registers diag/PropFault-v0)
from diag.online.env import MAX_REWARD, PropFaultEnv
from propsim.io.errors import UserError

NAN, INF = float("nan"), float("inf")


@pytest.mark.parametrize("key, value", [
    ("flight_s", "30"), ("flight_s", NAN), ("flight_s", INF), ("flight_s", None),
    ("hop_s", "0.1"), ("hop_s", NAN), ("hop_s", -INF),
    ("fault_probability", NAN), ("fault_probability", "half"),
    ("reward_true_alarm", NAN), ("reward_true_alarm", INF), ("reward_true_alarm", "1"),
    ("reward_correct_rejection", NAN), ("delay_tau_s", INF), ("delay_tau_s", "1"),
    ("penalty_false_alarm", NAN), ("penalty_missed", "1"), ("penalty_missed", True),
    ("onset_window", "0.2,0.8"), ("onset_window", (0.2, NAN)), ("onset_window", (0.2,)),
    ("hold_s", (1.0, "x")), ("ramp_s", (INF, INF)), ("ramp_s", 1.0),
    ("max_steps", NAN), ("max_steps", INF), ("max_steps", "10"), ("max_steps", 2.5),
    ("reveal_future", "no"),
])
def test_a_keyword_that_is_not_a_number_is_one_user_error_naming_it(key, value):
    with pytest.raises(UserError, match=key):
        PropFaultEnv(airframes=("quad_a",), **{key: value})
    with pytest.raises(UserError, match=key):  # the registered environment too
        gymnasium.make("diag/PropFault-v0", airframes=("quad_a",), **{key: value})


def test_good_keywords_still_build_the_environment():
    env = PropFaultEnv(airframes=("quad_a",), flight_s=3, hop_s=0.1, max_steps=10.0,
                       onset_window=[0.2, 0.8], reveal_future=False)
    assert env.max_steps == 10.0 and env.hops_per_flight == 30


def test_a_flight_that_would_not_fit_in_memory_is_refused_before_reset(monkeypatch):
    import diag.online.env as env_module

    monkeypatch.setattr(env_module, "available_memory_bytes", lambda: 1e9)
    with pytest.raises(UserError, match="flight of 3600 s.*needs about 5.76 GB"):
        PropFaultEnv(airframes=("quad_a",), flight_s=3600.0)


# ---- rewards: always finite, so are their squares that a learner keeps ----

# Mostly within the bounds, so most examples play episodes; now and then an extreme.
EXTREMES = st.sampled_from([0.0, -0.0, 5e-324, 1e6, -1e6, 1e200, -1e308, 10 ** 400])
REWARD_VALUES = st.floats(-1e6, 1e6) | st.floats(-1e6, 1e6) | st.floats(-1e6, 1e6) | EXTREMES
PENALTY_VALUES = st.floats(0, 1e6) | st.floats(0, 1e6) | st.floats(0, 1e6) | EXTREMES


@settings(max_examples=60, deadline=None, derandomize=True)
@given(rewards=st.fixed_dictionaries({
    "reward_true_alarm": REWARD_VALUES, "reward_correct_rejection": REWARD_VALUES,
    "penalty_false_alarm": PENALTY_VALUES, "penalty_missed": PENALTY_VALUES,
    "delay_tau_s": st.floats(5e-324, 1e308) | st.sampled_from([5e-324, 1e-300, 10 ** 400])}),
    policy=st.sampled_from(["at_onset", "late", "early", "never"]))
def test_every_reward_is_finite_or_the_keyword_is_refused(rewards, policy):
    try:
        env = PropFaultEnv(airframes=("quad_a",), flight_s=2.0, fault_probability=0.5,
                           **rewards)
    except UserError as exc:
        assert any(key in str(exc) for key in rewards), exc
        return
    normalised = gymnasium.wrappers.NormalizeReward(env)  # keeps the returns' variance
    for episode in range(3):
        _, info = normalised.reset(seed=episode)
        onset = env.flight.onset_s
        alarm_at = {"at_onset": onset, "late": None if onset is None else onset + 0.5,
                    "early": 0.0, "never": None}[policy]
        while True:
            alarm = alarm_at is not None and info["t_s"] > alarm_at
            _, reward, terminated, _, info = normalised.step(int(alarm))
            raw = env._final_reward() if terminated else 0.0
            assert math.isfinite(raw) and abs(raw) <= MAX_REWARD
            assert math.isfinite(reward), (rewards, policy, info["outcome"])
            if terminated:
                break


def test_a_reward_too_large_to_square_is_refused():
    for key in ("reward_true_alarm", "penalty_missed"):
        with pytest.raises(UserError, match=f"{key}: must lie between"):
            PropFaultEnv(airframes=("quad_a",), **{key: 1e200})
    with pytest.raises(UserError, match="delay_tau_s: must be a finite number"):
        PropFaultEnv(airframes=("quad_a",), delay_tau_s=10 ** 400)
