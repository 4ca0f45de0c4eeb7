"""Localisation from ESC rpm: the broken rotor spins up against the others, by how much it broke."""

import numpy as np
import pytest

from diag.online.env import PropFaultEnv
from diag.online.localise import (
    broken_rotor,
    rpm_per_hop,
    severity_boundary,
    severity_kind,
    speed_rise,
)


@pytest.mark.slow
def test_the_rotor_that_broke_is_named_and_a_worse_break_rises_more():
    env = PropFaultEnv(airframes=("quad_a",), flight_s=8.0, fault_probability=1.0,
                       onset_window=(0.6, 0.7))
    rises = {}
    for seed in range(4):
        env.reset(seed=seed)
        flight = env.unwrapped.flight
        rpm = rpm_per_hop(flight.recipe, env.hop_samples)
        assert rpm.shape == (env.hops_per_flight, len(flight.recipe["rotors"]))
        alarm = int(flight.onset_s / env.hop_s) + 3  # 0.3 s after the break
        assert broken_rotor(rpm, alarm) == flight.faulty_rotor
        rises.setdefault(flight.condition, []).append(
            speed_rise(rpm, alarm)[flight.faulty_rotor])
    if len(rises) == 2:
        assert np.median(rises["prop_a"]) > np.median(rises["prop_b"])


def test_severity_boundary_sits_between_the_two_kinds():
    boundary = severity_boundary({"prop_a": [0.15, 0.16], "prop_b": [0.04, 0.05]})
    assert 0.05 < boundary < 0.15
    assert severity_kind(0.14, boundary, ("prop_b", "prop_a")) == "prop_a"
    assert severity_kind(0.05, boundary, ("prop_b", "prop_a")) == "prop_b"
    assert severity_boundary({"prop_a": [0.15]}) is None
