"""One flight for the online-detection environment: airframe, thrust profile, maybe a break.

``draw_flight(settings, rng)`` is a pure function of the settings and the generator's draws:
every random choice is taken from ``rng`` in a fixed order, and the audio itself comes from a
propsim recipe whose seed is also drawn from ``rng``, so the flight can be re-rendered bit for
bit from ``Flight.recipe`` alone (scaper's idea: the item carries its full recipe).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from propsim.datasets.airframe import THRUST_LEVELS, Airframe, load_airframe
from propsim.datasets.recipe import sample_recipe
from propsim.io.errors import UserError
from propsim.physics.synth import render

DEFAULT_AIRFRAMES = ("quad_a", "quad_b")  # built-in airframes (propsim/configs/airframes)
FAULT_CONDITIONS = ("prop_a", "prop_b")
BASE_THRUST = "medium"  # the recipe's nominal rpm; the profile scales it per level


# A flight shorter than a detector window plus a little is never judged fairly; a longer one
# than an hour renders gigabytes at once. Thrust segments shorter than this would draw
# millions of breakpoints.
MIN_FLIGHT_S = 2.0
MAX_FLIGHT_S = 3600.0
MIN_SEGMENT_S = 0.05


@dataclass(frozen=True)
class FlightSettings:
    """What varies between flights, and how. Times in seconds, the onset window in fractions."""
    airframes: tuple = DEFAULT_AIRFRAMES  # YAML paths or bare names such as "quad_b"
    flight_s: float = 30.0
    fault_probability: float = 0.5
    onset_window: tuple = (0.2, 0.8)  # the break falls uniformly in this part of the flight
    conditions: tuple = FAULT_CONDITIONS  # which broken propellers a faulty flight draws from
    hold_s: tuple = (2.0, 6.0)  # each thrust level is held this long...
    ramp_s: tuple = (0.5, 2.0)  # ...then ramps to another level over this long

    def __post_init__(self):
        # tuples, so the settings hash, compare and pickle the same whatever the caller passed
        for name in ("airframes", "onset_window", "conditions", "hold_s", "ramp_s"):
            value = getattr(self, name)
            object.__setattr__(self, name, (value,) if isinstance(value, str) else tuple(value))
        check_settings(self)


@dataclass(frozen=True)
class Flight:
    samples: np.ndarray  # float32 in [-1, 1], the whole flight
    sample_rate: int
    onset_s: float | None  # when the blade breaks; None for a healthy flight
    condition: str  # healthy, prop_a or prop_b
    faulty_rotor: int | None
    airframe: str
    thrust_profile: tuple  # ((time_s, level), ...) breakpoints, linear ramps between them
    recipe: dict  # propsim recipe: synth.render(recipe) gives ``samples`` again


def check_settings(s: FlightSettings) -> None:
    """Reject bad settings with the setting's name and the reason, before any flight is drawn."""
    if not s.airframes:
        raise UserError("airframes: give at least one airframe YAML file")
    if not MIN_FLIGHT_S <= s.flight_s <= MAX_FLIGHT_S:
        raise UserError(f"flight_s: must lie between {MIN_FLIGHT_S:g} and {MAX_FLIGHT_S:g} "
                        f"seconds, got {s.flight_s}")
    if not 0.0 <= s.fault_probability <= 1.0:
        raise UserError(f"fault_probability: must lie in [0, 1], got {s.fault_probability}")
    lo, hi = _pair("onset_window", s.onset_window)
    if not 0.0 <= lo <= hi < 1.0:
        raise UserError(f"onset_window: fractions of the flight with 0 <= start <= end < 1, "
                        f"got {list(s.onset_window)}")
    bad = [c for c in s.conditions if c not in FAULT_CONDITIONS]
    if bad or not s.conditions:
        raise UserError(f"conditions: use one or more of {', '.join(FAULT_CONDITIONS)}, "
                        f"got {list(s.conditions)}")
    for name in ("hold_s", "ramp_s"):
        lo, hi = _pair(name, getattr(s, name))
        if not MIN_SEGMENT_S <= lo <= hi <= MAX_FLIGHT_S:
            raise UserError(f"{name}: a range [min, max] of seconds with {MIN_SEGMENT_S} <= "
                            f"min <= max <= {MAX_FLIGHT_S:g}, got {list(getattr(s, name))}")


def _pair(name: str, value) -> tuple:
    if len(value) != 2:
        raise UserError(f"{name}: expected two numbers [min, max], got {list(value)}")
    return float(value[0]), float(value[1])


def load_airframes(paths) -> tuple[Airframe, ...]:
    return tuple(load_airframe(p) for p in paths)


def draw_flight(settings: FlightSettings, rng: np.random.Generator,
                frames: tuple | None = None, render_recipe=render) -> Flight:
    """Draw and render one flight. ``frames`` are the loaded ``settings.airframes`` (pass them to
    skip re-reading the YAML files on every flight). ``render_recipe``: ``synth.render`` or
    anything that returns the same samples for a recipe (a cache of rendered flights)."""
    frames = frames if frames is not None else load_airframes(settings.airframes)
    # Fixed draw order, the same for healthy and faulty flights: the thrust profile, whose
    # number of draws depends on flight_s, comes last so it cannot shift the other choices.
    frame = frames[int(rng.integers(len(frames)))]
    broken = bool(rng.random() < settings.fault_probability)
    lo, hi = settings.onset_window
    onset_s = float(rng.uniform(lo, hi) * settings.flight_s)
    condition = settings.conditions[int(rng.integers(len(settings.conditions)))]
    seed = int(rng.integers(2**63))
    profile = draw_thrust_profile(rng, settings.flight_s, settings.hold_s, settings.ramp_s)

    if not broken:
        condition, onset_s = "healthy", None
    recipe = sample_recipe(frame, condition, BASE_THRUST, seed, settings.flight_s,
                           fault_onset_s=onset_s, thrust_profile=[list(p) for p in profile])
    return Flight(samples=render_recipe(recipe), sample_rate=recipe["sample_rate"], onset_s=onset_s,
                  condition=condition, faulty_rotor=recipe["faulty_rotor"], airframe=frame.name,
                  thrust_profile=profile, recipe=recipe)


def draw_thrust_profile(rng: np.random.Generator, flight_s: float, hold_s=(2.0, 6.0),
                        ramp_s=(0.5, 2.0)) -> tuple:
    """Breakpoints ``((time_s, level), ...)``: hold a level, ramp to a different one, repeat.

    The last ramp may end after the flight; propsim interpolates, so the flight ends mid-ramp.
    """
    level = THRUST_LEVELS[int(rng.integers(len(THRUST_LEVELS)))]
    points, t = [(0.0, level)], 0.0
    while True:
        t += float(rng.uniform(*hold_s))
        if t >= flight_s:
            return tuple(points)
        points.append((t, level))  # end of the hold
        others = [x for x in THRUST_LEVELS if x != level]
        level = others[int(rng.integers(len(others)))]
        t += float(rng.uniform(*ramp_s))
        points.append((t, level))  # end of the ramp
