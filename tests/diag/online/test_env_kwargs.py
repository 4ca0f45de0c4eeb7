"""PropFault-v0's keywords given as text, NaN, infinity or the wrong shape are one UserError
naming the keyword, never a traceback from deep inside (issue 25, the env kwargs)."""

import gymnasium
import pytest

import diag  # noqa: F401  (registers diag/PropFault-v0)
from diag.online.env import PropFaultEnv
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
