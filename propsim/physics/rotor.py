"""Rotor physics: shaft speed from thrust, and what a shortened blade does to speed and tones.

Every function here is pure and cheap; the waveform synthesis lives in ``synth.py``.
Sources are in docs/ARCHITECTURE.md, physics (thrust law, blade-pass and shaft orders, imbalance
growing with rpm^2).
"""

from __future__ import annotations

import numpy as np

AIR_DENSITY = 1.225  # kg/m^3, sea level
GRAVITY = 9.80665
INCH = 0.0254


def hover_rpm(thrust_n: float, diameter_in: float, thrust_coefficient: float) -> float:
    """Shaft rpm that gives ``thrust_n`` newtons: T = C_T rho n^2 D^4, n in rev/s."""
    d = diameter_in * INCH
    n = np.sqrt(thrust_n / (thrust_coefficient * AIR_DENSITY * d**4))
    return float(60.0 * n)


def blade_radii(diameter_in: float, blades: int, damaged_length_in: float | None) -> np.ndarray:
    """Radius of each blade in inches; a damaged propeller has blade 0 broken short.

    Tip-to-tip length of a broken propeller is the healthy radius plus the broken blade's radius.
    """
    radius = diameter_in / 2
    radii = np.full(blades, radius)
    if damaged_length_in is not None:
        radii[0] = damaged_length_in - radius
    return radii


def blade_thrust_share(radii: np.ndarray, healthy_radius: float) -> np.ndarray:
    """Each blade's thrust relative to a healthy blade at the same rpm.

    Blade-element lift grows with (omega r)^2 dr, so a blade of radius R lifts as R^3.
    """
    return (radii / healthy_radius) ** 3


def damaged_rpm_factor(radii: np.ndarray, healthy_radius: float) -> float:
    """How much faster a rotor with these blades spins to hold the thrust of a healthy one.

    Thrust at fixed rpm drops to mean(share); holding thrust, n grows as mean(share)^-1/2.
    """
    return float(np.mean(blade_thrust_share(radii, healthy_radius)) ** -0.5)


def imbalance_moment(radii: np.ndarray, healthy_radius: float) -> float:
    """First mass moment of the missing blade tips, in units of healthy_radius^2.

    A uniform blade's missing tip from r0 to R has moment proportional to (R^2 - r0^2)/2;
    the once-per-turn force is this moment times omega^2.
    """
    return float(np.sum(healthy_radius**2 - radii**2) / 2 / healthy_radius**2)


def shaft_order_spectrum(blade_gains: np.ndarray, orders: np.ndarray, decay: float) -> np.ndarray:
    """Complex amplitude of each shaft order for blades with loading ``blade_gains``.

    Each blade emits the same loading pulse, scaled by its gain and offset by 1/B turn, so
    shaft order k has amplitude envelope(k) * mean_b(g_b exp(-2 pi i k b / B)). Equal blades
    cancel at every order that is not a multiple of B; a weak blade leaves energy at all of them.
    The envelope falls as exp(-(k/B)/decay) per blade-pass harmonic (docs/ARCHITECTURE.md, physics).
    """
    blades = len(blade_gains)
    b = np.arange(blades)
    phasors = np.exp(-2j * np.pi * np.outer(orders, b) / blades)
    return np.exp(-(orders / blades - 1) / decay) * (phasors @ blade_gains) / blades
