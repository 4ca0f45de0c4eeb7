"""An airframe described in YAML: rotors, propeller, motor, thrust levels, microphone, room, noise.

Ranges (``[min, max]``) are what varies from clip to clip; everything else is fixed for the
airframe. ``load_airframe`` rejects unknown keys, wrong types and bad values with file, key and
reason. Units are in the key names.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from propsim.io.schema import (
    Range,
    Vec3,
    build,
    builtin_folder,
    find_yaml,
    load_yaml_file,
    spec,
    to_dict,
)
from propsim.physics.damage import Severity
from propsim.physics.recording import Recording

AIRFRAMES = builtin_folder("propsim", "configs", "airframes")  # the shipped airframe files
CONDITIONS = ("healthy", "prop_a", "prop_b")
THRUST_LEVELS = ("low", "medium", "high")


@dataclass(frozen=True)
class Coaxial:
    """A coaxial pair's geometry and aerodynamics (used only by ``layout: coaxial``).

    The lower propeller works in the upper one's slipstream and gives less thrust at the same
    speed, so it spins faster for its share (Theys et al., IMAV 2016; Tyto Robotics' coaxial
    study); 1.1 is our assumption, not a measurement. Counter-rotating blades cross at the sum
    of the two blade-pass rates, so the pair also sounds interaction tones at multiples of
    B (f_upper + f_lower), "significant throughout the spectra" (Fenyvesi, Kriegseis and
    Horvath, Phys. Fluids 34, 047105, 2022); their level is ours too.
    """
    spacing: float = spec(0.25, gt=0, le=2)  # lower disc this many diameters under the upper
    lower_rpm_factor: float = spec(1.1, ge=1, le=1.5)
    interaction_db: float = spec(-10.0, ge=-80, le=10)  # first tone re the lower rotor's sound


@dataclass(frozen=True)
class Rotors:
    count: int = spec(ge=2, le=12)
    arm_length_m: float = spec(gt=0, le=5)
    # x: first arm at 45 deg; plus: at 0 deg; coaxial: count / 2 arms as in x, each with an
    # upper and a counter-rotating lower rotor (a Y6 or an X8)
    layout: str = spec("x", choices=("x", "plus", "coaxial"))
    height_m: float = spec(0.0, ge=-2, le=2)  # rotor disc above the body centre
    coaxial: Coaxial = field(default_factory=Coaxial)

    def problem(self):
        if self.layout == "coaxial" and self.count % 2:
            return "count", "a coaxial layout needs an even count (upper and lower pairs)"
        return None


@dataclass(frozen=True)
class Propeller:
    diameter_in: float = spec(ge=1, le=80)
    pitch_in: float = spec(gt=0, le=80)
    blades: int = spec(ge=2, le=6)
    thrust_coefficient: float = spec(0.11, ge=0.01, le=1)  # C_T in T = C_T rho n^2 D^4
    # tones fall as exp(-n / decay) per BPF harmonic n
    harmonic_decay: float = spec(10.0, ge=0.1, le=1000)


@dataclass(frozen=True)
class Motor:
    poles: int = spec(14, ge=2, le=100)
    # electrical tones at poles/2 shaft orders, re BPF tone
    tone_level_db: float = spec(-22.0, ge=-200, le=0)
    pwm_hz: float = spec(2000.0, gt=0, le=96000)  # commutation / PWM line
    pwm_level_db: float = spec(-35.0, ge=-200, le=0)


@dataclass(frozen=True)
class Thrust:
    """Total thrust at each command level, as a multiple of the aircraft's weight."""
    low: float = spec(0.8, ge=0.1, le=10)
    medium: float = spec(1.0, ge=0.1, le=10)
    high: float = spec(1.25, ge=0.1, le=10)

    def problem(self):
        if not self.low < self.medium < self.high:
            return "medium", "thrust levels must rise: low < medium < high"
        return None


@dataclass(frozen=True)
class Damage:
    """Tip-to-tip length of a propeller with one blade broken short, per fault condition."""
    prop_a_in: float = spec(8.6, gt=0)
    prop_b_in: float = spec(9.6, gt=0)
    # once-per-turn tone of prop_a at hover, re BPF tone
    imbalance_db: float = spec(0.0, ge=-200, le=20)


@dataclass(frozen=True)
class Microphone:
    mount: str = spec("body", choices=("body", "ground"))
    # body: offset from the body centre; ground: offset from the point on the ground below it.
    position_m: Vec3 = spec((0.0, 0.0, -0.05), ge=-100, le=100)
    jitter_m: float = spec(0.02, ge=0, le=1)


@dataclass(frozen=True)
class Environment:
    kind: str = spec("free_field", choices=("free_field", "room"))
    altitude_m: Range = spec((1.5, 3.0), gt=0, le=100)  # rotor height above the floor or ground
    room_min_m: Vec3 = spec((5.0, 4.0, 3.0), ge=1, le=50)
    room_max_m: Vec3 = spec((9.0, 7.0, 4.0), ge=1, le=50)
    rt60_s: Range = spec((0.2, 0.6), ge=0.05, le=5)
    max_order: int = spec(12, ge=0, le=40)  # image-source order cap keeps rendering fast

    def problem(self):
        if any(a > b for a, b in zip(self.room_min_m, self.room_max_m)):
            return "room_min_m", "each room dimension must be at most room_max_m"
        return None


@dataclass(frozen=True)
class Background:
    snr_db: Range = spec((10.0, 30.0), ge=-40, le=120)
    colour: str = spec("pink", choices=("white", "pink", "brown"))


@dataclass(frozen=True)
class Variation:
    """How much a clip differs from the next one of the same cell."""
    rotor_spread_pct: float = spec(1.0, ge=0, le=10)  # rotor-to-rotor rpm difference (sigma)
    rpm_wander_pct: float = spec(0.5, ge=0, le=10)  # slow shaft-speed wander (sigma)
    wind_pct: Range = spec((0.0, 0.5), ge=0, le=10)  # extra wander from gusts
    harmonic_jitter_db: float = spec(2.0, ge=0, le=20)
    # healthy props are not perfect
    residual_imbalance_db: Range = spec((-45.0, -32.0), ge=-200, le=0)
    broadband_db: Range = spec((-18.0, -8.0), ge=-200, le=20)  # broadband level re BPF tone
    level_dbfs: Range = spec((-30.0, -16.0), ge=-120, le=-3)  # recording gain: clip RMS


@dataclass(frozen=True)
class Unevenness:
    """A healthy airframe's own unevenness, the same on every flight: how mismatched each
    rotor's blades are, which of them are heavier, and each rotor's steady trim. A real drone
    carries these from one flight to the next, where ``variation`` draws them anew per clip;
    with them, only a change against the drone's own sound tells a fault. One value per rotor,
    in the order of the rotors."""
    blade_mismatch_db: tuple[float, ...] = spec(ge=-200, le=0)  # as residual_imbalance_db
    rpm_trim_pct: tuple[float, ...] = spec(ge=-10, le=10)  # offset from the rotors' mean speed
    pattern_seed: int = spec(0, ge=0, le=2**32 - 1)  # draws which blades are heavier, once


@dataclass(frozen=True)
class Airframe:
    name: str = spec(slug=True)  # part of every clip's file name
    mass_kg: float = spec(gt=0, le=100)
    rotors: Rotors
    propeller: Propeller
    description: str = ""
    sample_rate: int = spec(16000, ge=4000, le=192000)
    motor: Motor = field(default_factory=Motor)
    thrust: Thrust = field(default_factory=Thrust)
    damage: Damage = field(default_factory=Damage)
    microphone: Microphone = field(default_factory=Microphone)
    environment: Environment = field(default_factory=Environment)
    background: Background = field(default_factory=Background)
    variation: Variation = field(default_factory=Variation)
    severity: Severity = field(default_factory=Severity)  # of propsim.physics.damage's kinds
    recording: Recording | None = None  # propsim.physics.recording's chain; off if absent
    unevenness: Unevenness | None = None  # the healthy drone's own; drawn per clip if absent
    source: str | None = None  # the file it came from, for error messages

    def problem(self):
        if self.unevenness is not None:
            for key in ("blade_mismatch_db", "rpm_trim_pct"):
                values = getattr(self.unevenness, key)
                if len(values) != self.rotors.count:
                    return (f"unevenness.{key}", f"one value per rotor: {self.rotors.count} "
                            f"rotors, got {len(values)}")
        if self.environment.kind == "room":
            outside = self._microphone_outside_room()
            if outside:
                return "microphone.position_m", outside
        d = self.propeller.diameter_in
        for key in ("prop_a_in", "prop_b_in"):
            length = getattr(self.damage, key)
            if not d / 2 < length < d:
                return (f"damage.{key}", f"a damaged propeller must be shorter than the healthy "
                        f"{d} in and longer than its hub half ({d / 2} in), got {length}")
        return None

    def _microphone_outside_room(self) -> str | None:
        """Why the microphone could leave the smallest room, or None if it never can."""
        mic, env, arm = self.microphone, self.environment, self.rotors.arm_length_m
        x, y, z = mic.position_m
        j = mic.jitter_m
        smallest = env.room_min_m
        half_xy = min(smallest[:2]) / 2
        if max(arm, (x * x + y * y) ** 0.5 + j * 2**0.5) + 0.1 >= half_xy:
            return f"the drone and microphone do not fit in the smallest room {list(smallest)} m"
        if mic.mount == "ground":
            low, high = z - j, z + j
        else:
            low, high = env.altitude_m[0] + z - j, env.altitude_m[1] + z + j
        if (low <= 0 or high >= smallest[2]
                or env.altitude_m[1] + self.rotors.height_m >= smallest[2]):
            return (f"the microphone or rotors can leave the room: "
                    f"height {low:.2f} to {high:.2f} m "
                    f"in a room {smallest[2]} m high")
        return None

    def damaged_length_in(self, condition: str) -> float | None:
        return {"healthy": None, "prop_a": self.damage.prop_a_in,
                "prop_b": self.damage.prop_b_in}[condition]

    def to_dict(self) -> dict:
        out = to_dict(self)
        out.pop("source")
        # sections added later are left out when at their defaults, so the settings recorded
        # for an existing airframe (and a dataset folder's resume check) stay as they were
        for name, default in _LATER_SECTIONS.items():
            if getattr(self, name) == default():
                out.pop(name)
        if self.rotors.layout != "coaxial":  # its pairs' settings mean nothing otherwise
            out["rotors"].pop("coaxial")
        return out


_LATER_SECTIONS = {"severity": Severity, "recording": lambda: None, "unevenness": lambda: None}


def parse_airframe(data: dict, source: str = "<airframe>") -> Airframe:
    frame = build(Airframe, data, "", source)
    return Airframe(**{**frame.__dict__, "source": source})


def load_airframe(path: str | Path) -> Airframe:
    """An airframe file, or a built-in airframe by name (``quad_b``)."""
    path = find_airframe(path)
    return parse_airframe(load_yaml_file(path), str(path))


def find_airframe(name: str | Path) -> Path:
    """The file of an airframe: ``name`` when it exists, else the built-in of that name."""
    return find_yaml(name, AIRFRAMES, "airframe")
