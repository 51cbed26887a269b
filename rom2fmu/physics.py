"""Physical constants, unit conversions and the lumped-vessel formulas: the one place for each.

Standard library only, so that an FMU can carry it beside the network model and the solver.
CGS throughout: lengths in cm, pressures in dyn/cm^2 (barye), flows in mL/s = cm^3/s,
density in g/cm^3, dynamic viscosity in poise (g/(cm s)).
"""
from __future__ import annotations

import math

MMHG = 1333.22387415
"""dyn/cm^2 per mmHg (133.322387415 Pa, the conventional millimetre of mercury)."""

BLOOD_DENSITY = 1.06
"""g/cm^3, the reference pipeline's blood density."""

BLOOD_VISCOSITY = 0.04
"""poise, the reference pipeline's (Newtonian) blood viscosity."""

KT_STENOSIS = 1.52
"""Turbulent loss coefficient of the stenosis model (Young and Tsai 1973; the reference's value)."""

ML_PER_S_PER_L_PER_MIN = 1000.0 / 60.0
"""mL/s in one L/min."""


def poiseuille_resistance(viscosity: float, length_cm: float, radius_cm: float) -> float:
    """R = 8 mu l / (pi r^4) [dyn s/cm^5] of a uniform tube."""
    return 8.0 * viscosity * length_cm / (math.pi * radius_cm**4)


def inductance(density: float, length_cm: float, radius_cm: float) -> float:
    """L = rho l / (pi r^2) [g/cm^4] of a uniform tube."""
    return density * length_cm / (math.pi * radius_cm**2)


def capacitance(length_cm: float, radius_cm: float, eh_over_r: float) -> float:
    """C = 3 l pi r^2 / (2 Eh/r) [cm^5/dyn] of a thin elastic tube with wall stiffness Eh/r [dyn/cm^2]."""
    return 3.0 * length_cm * math.pi * radius_cm**2 / (2.0 * eh_over_r)


def olufsen_eh_over_r(radius_cm: float, k1: float, k2: float, k3: float) -> float:
    """Olufsen's wall stiffness Eh/r = k1 exp(k2 r) + k3 [dyn/cm^2] (k1, k3 in dyn/cm^2, k2 in 1/cm)."""
    return k1 * math.exp(k2 * radius_cm) + k3


def stenosis_coefficient(density: float, area_ratio_factor: float, kt: float = KT_STENOSIS) -> float:
    """svZeroDSolver's stenosis coefficient Kt rho / 2 * f [g/cm^7], with f = (A0/As - 1)^2 / A0^2."""
    return kt * density / 2.0 * area_ratio_factor
