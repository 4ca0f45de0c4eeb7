"""A family of airframes: ranges and choices instead of values, and seeded draws from it.

A family file (``configs/families/*.yaml``) is validated as strictly as an airframe file
(unknown keys, wrong types, a minimum above its maximum, an empty list of choices, an unknown
kind of damage, a severity out of range: file, key and reason). ``draw_airframes(family, n,
seed)`` draws ``n`` airframes, each one an ordinary airframe that passes ``parse_airframe``, so
what the simulator checks for an airframe it checks for every member of a family too.

What scales with what (docs/ARCHITECTURE.md, physics): the mass follows the disc loading (weight
per rotor-disc area, 40 to 100 N/m^2 for small multirotors; quad_a at 1.4 kg on four 10 in discs
is 68 N/m^2), so hover rpm from T = C_T rho n^2 D^4 stays in the measured range; the pitch is a
ratio of the diameter (4.5 in on 10 in is 0.45); the arms are long enough that neighbouring
propellers do not overlap; the paper's broken lengths keep their ratio to the diameter (8.6 and
9.6 on 10 in).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from propsim.datasets.airframe import Airframe, load_airframe, parse_airframe
from propsim.io.errors import UserError
from propsim.io.schema import Range, build, builtin_folder, find_yaml, load_yaml_file, spec, to_dict
from propsim.physics.damage import DAMAGE_KINDS, PAPER_FAULTS, Severity
from propsim.physics.recording import Recording
from propsim.physics.rotor import GRAVITY, INCH

FAMILIES = builtin_folder("propsim", "configs", "families")
SIMILAR_DIAMETER = 0.15  # a draw this close to an excluded airframe (same rotors and blades) is
MAX_REDRAWS = 50  # redrawn, at most this many times
OWN_ROTOR_DB = 4.0  # a member's rotors' blade mismatch lies within this of the member's level
MAX_AIRFRAMES = 10_000  # members of one fleet: each is a YAML file and a few dozen clips at least


@dataclass(frozen=True)
class Family:
    name: str
    description: str = ""
    rotor_count: tuple[int, ...] = (3, 4, 6, 8)  # choices
    blades: tuple[int, ...] = (2, 3, 4, 5)
    diameter_in: Range = spec((2.0, 30.0), gt=0)
    pitch_ratio: Range = spec((0.35, 0.8), gt=0)  # pitch / diameter
    thrust_coefficient: Range = spec((0.08, 0.14), gt=0)
    disc_loading_n_per_m2: Range = spec((40.0, 100.0), gt=0)
    arm_clearance: Range = spec((1.05, 1.5), ge=1)  # arm length over the no-overlap minimum
    motor_poles: tuple[int, ...] = (12, 14, 22)
    harmonic_decay: Range = spec((6.0, 14.0), gt=0)
    microphone_mount: tuple[str, ...] = ("body", "ground")
    environment: tuple[str, ...] = ("free_field", "room")
    background_colour: tuple[str, ...] = ("white", "pink", "brown")
    snr_db: Range = (5.0, 30.0)
    # healthy propellers' blade-to-blade mismatch (airframe variation); None: the airframe's
    # default. Real props are less even than -45 to -32 dB, and a model that never heard an
    # uneven healthy rotor calls every real one broken.
    residual_imbalance_db: Range | None = spec(None, ge=-200, le=0)
    # how far a healthy airframe's rotors differ in speed, and how much each wanders (sigma, %),
    # drawn once per member; None: the airframe's default. A hovering multirotor trims its
    # rotors several percent apart, so a healthy rotor's lines do not all coincide. No shipped
    # family sets them: tried once (with the soundscape mixed in too), the model learnt less.
    rotor_spread_pct: Range | None = spec(None, ge=0, le=10)
    rpm_wander_pct: Range | None = spec(None, ge=0, le=10)
    # each member's own healthy unevenness (airframe ``unevenness``), drawn once per member:
    # its blades' mismatch level from this range (one level per airframe, each rotor within
    # OWN_ROTOR_DB of it), which blades are heavier, and each rotor's trim (sigma own_trim_pct).
    # None: mismatch drawn anew per clip, as before. Drawn last, so other members' draws stay.
    own_unevenness_db: Range | None = spec(None, ge=-200, le=0)
    own_trim_pct: float = spec(1.5, ge=0, le=10)
    # share of members built as coaxial pairs (a Y6 where 3 or 6 rotors were drawn, else an
    # X8); drawn only when above 0, so older families keep their draws and bytes
    coaxial_share: float = spec(0.0, ge=0, le=1)
    damage_kinds: tuple[str, ...] = DAMAGE_KINDS  # besides the paper's prop_a and prop_b
    severity: Severity = field(default_factory=Severity)
    recording: Recording | None = None  # every member's (propsim.physics.recording)
    exclude: tuple[str, ...] = ("quad_a", "quad_b")  # airframes a draw must not resemble
    airframes: int = spec(100, ge=1, le=MAX_AIRFRAMES)  # how many to draw unless told otherwise
    sample_rate: int = spec(16000, ge=4000)
    source: str | None = None

    def problem(self):
        choices = {"rotor_count": (self.rotor_count, range(3, 13)), "blades": (self.blades,
                   range(2, 7)), "motor_poles": (self.motor_poles, range(2, 61, 2)),
                   "microphone_mount": (self.microphone_mount, ("body", "ground")),
                   "environment": (self.environment, ("free_field", "room")),
                   "background_colour": (self.background_colour, ("white", "pink", "brown")),
                   "damage_kinds": (self.damage_kinds, DAMAGE_KINDS)}
        for key, (values, allowed) in choices.items():
            if not values:
                return key, "an empty list of choices; give at least one"
            bad = [v for v in values if v not in allowed]
            if bad:
                return key, f"{bad[0]!r} is not allowed; use {', '.join(map(str, allowed))}"
        return None


def parse_family(data: dict, source: str = "<family>") -> Family:
    family = build(Family, data, "", source)
    return Family(**{**family.__dict__, "source": source})


def load_family(path: str | Path) -> Family:
    """A family file, or a built-in family by name (``fleet``)."""
    path = find_yaml(path, FAMILIES, "family")
    return parse_family(load_yaml_file(path), str(path))


def is_family_file(path: str | Path) -> bool:
    """Whether ``path`` names a family: a YAML file with no ``rotors`` (an airframe has them),
    or a built-in family."""
    candidate = Path(path)
    if candidate.is_file():
        return "rotors" not in load_yaml_file(candidate)
    return candidate.parent == Path(".") and (FAMILIES / f"{candidate.stem}.yaml").is_file()


def check_airframe_count(n) -> int:
    """How many airframes a fleet draws: a whole number from 1 to MAX_AIRFRAMES, refused in one
    line before anything is drawn or allocated."""
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_AIRFRAMES:
        raise UserError(f"airframes: a whole number from 1 to {MAX_AIRFRAMES}, got {n!r}; "
                        f"split a larger fleet into several")
    return n


def draw_airframes(family: Family, n: int, seed: int) -> list[Airframe]:
    """``n`` airframes drawn from the family, airframe i from its own seed."""
    check_airframe_count(n)
    excluded = [_excluded(family, name) for name in family.exclude]
    seeds = np.random.SeedSequence(seed).spawn(n)
    return [_draw_one(family, i, np.random.default_rng(s), excluded) for i, s in enumerate(seeds)]


def _excluded(family: Family, name: str) -> Airframe:
    try:
        return load_airframe(name)
    except UserError as exc:
        raise UserError(f"{family.source}: exclude: {exc}") from None


def _draw_one(family: Family, index: int, rng, excluded: list[Airframe]) -> Airframe:
    for _ in range(MAX_REDRAWS):
        data = airframe_data(family, f"{family.name}_{index:03d}", rng)
        if not any(resembles(data, other) for other in excluded):
            return parse_airframe(data, f"{family.source}: airframe {index}")
    raise UserError(f"{family.source}: exclude: {MAX_REDRAWS} draws of airframe {index} all "
                    f"resemble an excluded airframe ({', '.join(family.exclude)}: the same "
                    f"rotor and blade counts within {SIMILAR_DIAMETER:.0%} of the diameter); "
                    f"widen rotor_count, blades or diameter_in, or exclude fewer")


def resembles(data: dict, other: Airframe) -> bool:
    """Is the drawn airframe ``data`` shaped like ``other``: the same rotor and blade counts
    and a diameter within SIMILAR_DIAMETER of it."""
    same_shape = (data["rotors"]["count"] == other.rotors.count
                  and data["propeller"]["blades"] == other.propeller.blades)
    ratio = data["propeller"]["diameter_in"] / other.propeller.diameter_in
    return same_shape and abs(ratio - 1) < SIMILAR_DIAMETER


def airframe_data(family: Family, name: str, rng) -> dict:
    """One airframe's YAML mapping, every value drawn from the family in a fixed order."""
    pick = lambda values: values[int(rng.integers(len(values)))]  # noqa: E731
    count, blades = pick(family.rotor_count), pick(family.blades)
    diameter = float(np.exp(rng.uniform(*np.log(family.diameter_in))))  # as many small as large
    pitch = rng.uniform(*family.pitch_ratio) * diameter
    c_t = rng.uniform(*family.thrust_coefficient)
    loading = rng.uniform(*family.disc_loading_n_per_m2)
    clearance = rng.uniform(*family.arm_clearance)
    poles, decay = pick(family.motor_poles), rng.uniform(*family.harmonic_decay)
    mount, environment = pick(family.microphone_mount), pick(family.environment)
    colour = pick(family.background_colour)
    mic_offset = rng.uniform(-1.0, 1.0, 3)
    altitude = rng.uniform(1.0, 3.0)
    layout, arms = "x", count
    if family.coaxial_share and rng.uniform() < family.coaxial_share:
        layout, count = "coaxial", 6 if count in (3, 6) else 8
        arms = count // 2
    variation = _variation(family, rng)

    d_m = diameter * INCH
    arm = clearance * d_m / (2 * math.sin(math.pi / arms))  # neighbouring discs clear
    mass = loading * count * math.pi * d_m**2 / 4 / GRAVITY
    if environment == "room" and arm > 0.8:
        environment = "free_field"  # a large frame does not fly in the default rooms
    if mount == "body":
        position = [0.3 * arm * mic_offset[0], 0.3 * arm * mic_offset[1],
                    -0.02 - 0.06 * abs(mic_offset[2])]
    else:
        position = [1.0 * mic_offset[0], 1.0 * mic_offset[1], 0.1 + 0.3 * abs(mic_offset[2])]
    return {
        "name": name, "description": f"drawn from family {family.name}",
        "mass_kg": round(mass, 4), "sample_rate": family.sample_rate,
        "rotors": {"count": count, "layout": layout, "arm_length_m": round(arm, 4),
                   "height_m": 0.03},
        "propeller": {"diameter_in": round(diameter, 3), "pitch_in": round(pitch, 3),
                      "blades": blades, "thrust_coefficient": round(c_t, 4),
                      "harmonic_decay": round(decay, 3)},
        "motor": {"poles": poles},
        "damage": {"prop_a_in": round(0.86 * diameter, 3), "prop_b_in": round(0.96 * diameter, 3)},
        "microphone": {"mount": mount, "position_m": [round(p, 4) for p in position]},
        "environment": {"kind": environment, "altitude_m": [round(altitude, 3),
                                                           round(altitude + 0.8, 3)],
                        "room_min_m": [6.0, 5.0, 4.2], "room_max_m": [10.0, 8.0, 5.0]},
        "background": {"snr_db": list(family.snr_db), "colour": colour},
        "severity": {k: list(getattr(family.severity, k)) for k in DAMAGE_KINDS},
        **({} if family.recording is None else {"recording": to_dict(family.recording)}),
        **({"variation": variation} if variation else {}),
        **({} if family.own_unevenness_db is None
           else {"unevenness": _own_unevenness(family, count, rng)}),
    }


def _own_unevenness(family: Family, rotors: int, rng) -> dict:
    """A member's ``unevenness`` section: the same blades and trim on every flight."""
    low, high = family.own_unevenness_db
    level = rng.uniform(low, high)
    mismatch = np.clip(level + rng.uniform(-OWN_ROTOR_DB, OWN_ROTOR_DB, rotors), low, high)
    trim = rng.normal(0.0, family.own_trim_pct, rotors)
    trim = np.clip(trim - trim.mean(), -10.0, 10.0)  # about the rotors' mean speed
    return {"blade_mismatch_db": [round(float(v), 2) for v in mismatch],
            "rpm_trim_pct": [round(float(v), 3) for v in trim],
            "pattern_seed": int(rng.integers(2**32))}


def _variation(family: Family, rng) -> dict:
    """The member's variation section: the family's blade mismatch range as it is, and a speed
    spread and wander drawn from theirs (drawn only when given, so older families keep their
    draws and their bytes)."""
    variation = {}
    if family.residual_imbalance_db is not None:
        variation["residual_imbalance_db"] = list(family.residual_imbalance_db)
    for key in ("rotor_spread_pct", "rpm_wander_pct"):
        if getattr(family, key) is not None:
            variation[key] = round(float(rng.uniform(*getattr(family, key))), 3)
    return variation


def family_conditions(family: Family, clips_per_cell: int) -> dict:
    """Clips per cell of each condition for every member: healthy as many as all faults."""
    faults = PAPER_FAULTS + tuple(family.damage_kinds)
    per_fault = max(1, round(clips_per_cell / len(faults))) if clips_per_cell else 0
    return {"healthy": clips_per_cell, **dict.fromkeys(faults, per_fault)}
