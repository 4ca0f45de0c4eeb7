"""Kinds of propeller damage beyond the paper's blade broken short, each from physics.

Every kind damages one blade (blade 0) of one rotor and is described by a ``severity`` drawn per
clip from the airframe's ``severity`` section. The physics and its sources are in
docs/ARCHITECTURE.md (physics, "More kinds of damage"); in short:

- ``chipped_tip``: a few per cent of one blade's radius gone. Lift scales as R^3 (blade-element
  theory, as for the broken blade), the missing tip's mass gives a once-per-turn force growing
  with omega^2. Severity: the fraction of the radius gone.
- ``bent_blade``: one blade bent, its pitch and so its lift changed, its radius and mass not.
  Blade-element lift is proportional to the angle of attack (thin-aerofoil lift slope, Leishman,
  Principles of Helicopter Aerodynamics, 2nd ed. 2006, ch. 3), so a pitch error changes that
  blade's loading; the rotor's other blades cannot cancel it (the aerodynamic 1/rev of rotor
  track and balance). Severity: the fraction of the blade's lift lost.
- ``added_mass``: tape or a chip of mud on one blade: no aerodynamic change at all, a mass
  unbalance U = m r whose force grows as U omega^2 (ISO 21940-11:2016, rigid-rotor balancing).
  Severity: the added mass as a fraction of one blade's mass, sitting at ADDED_MASS_RADIUS.
- ``cracked_blade``: a crack lowers the blade's bending stiffness (Dimarogonas, Vibration of
  cracked structures, Eng. Fracture Mech. 55(5), 1996), so the blade flaps and twists in its
  lowered first bending mode and its loading flutters at that frequency, putting sidebands at
  +/- the flutter frequency around every tone of that blade. Severity: the RMS fluctuation of
  the blade's loading, as a fraction of its mean.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from propsim.io.schema import Range, spec
from propsim.physics.rotor import blade_radii, damaged_rpm_factor, imbalance_moment

PAPER_FAULTS = ("prop_a", "prop_b")  # the paper's broken blades, lengths in the airframe
DAMAGE_KINDS = ("chipped_tip", "bent_blade", "added_mass", "cracked_blade")
ADDED_MASS_RADIUS = 0.8  # tape sits near the tip, at this fraction of the radius
CRACK_MEAN_LOSS = 0.3  # a cracked blade also twists a little: mean lift loss per unit severity
FLUTTER_HZ = (60.0, 250.0)  # first bending mode of a cracked small-propeller blade
FLUTTER_BANDWIDTH = 0.1  # the flutter is narrowband: this fraction of its centre frequency


@dataclass(frozen=True)
class Severity:
    """Per kind of damage, the range a clip's severity is drawn from (see the module doc)."""
    chipped_tip: Range = spec((0.02, 0.10), gt=0, le=0.5)
    bent_blade: Range = spec((0.05, 0.25), gt=0, le=0.6)
    added_mass: Range = spec((0.03, 0.15), gt=0, le=1.0)
    cracked_blade: Range = spec((0.05, 0.25), gt=0, le=0.5)


def damage_fault(frame, kind: str, severity: float, rotor: int, onset_s: float | None,
                 rng: np.random.Generator) -> dict:
    """The fault dict of a recipe for one kind of damage (``synth.render`` reads it)."""
    prop = frame.propeller
    radius = prop.diameter_in / 2
    radii = np.full(prop.blades, radius)
    loading = np.ones(prop.blades)
    moment = 0.0  # first mass moment of the change, in (blade mass x radius) units
    flutter = None
    if kind == "chipped_tip":
        radii = blade_radii(prop.diameter_in, prop.blades, prop.diameter_in - severity * radius)
        moment = imbalance_moment(radii, radius)
    elif kind == "bent_blade":
        loading[0] = 1 - severity
    elif kind == "added_mass":
        moment = severity * ADDED_MASS_RADIUS
    elif kind == "cracked_blade":
        loading[0] = 1 - CRACK_MEAN_LOSS * severity
        flutter = {"depth": float(severity), "hz": float(rng.uniform(*FLUTTER_HZ)),
                   "seed": int(rng.integers(2**63))}
    else:
        raise ValueError(f"unknown damage kind {kind!r}")  # checked by sample_recipe
    return {"kind": kind, "severity": float(severity), "rotor": rotor,
            "length_in": float(radius + radii[0]), "onset_s": onset_s,
            "blade_radii_in": radii.tolist(), "blade_loading": loading.tolist(),
            "rpm_factor": _rpm_factor(radii, loading, radius),
            "imbalance": imbalance_scale(frame) * moment, "flutter": flutter, "response_s": 0.1}


def imbalance_scale(frame) -> float:
    """Once-per-turn tone per unit mass moment: the airframe's ``imbalance_db`` is prop_a's."""
    prop = frame.propeller
    radius = prop.diameter_in / 2
    reference = imbalance_moment(blade_radii(prop.diameter_in, prop.blades, frame.damage.prop_a_in),
                                 radius)
    return float(10 ** (frame.damage.imbalance_db / 20) / reference)


def _rpm_factor(radii: np.ndarray, loading: np.ndarray, radius: float) -> float:
    """The controller holds the rotor's thrust: n grows as mean(lift share)^-1/2."""
    effective = radius * np.cbrt((radii / radius) ** 3 * loading)
    return damaged_rpm_factor(effective, radius)
