"""The default inflow sized to the vessel: a physiological mean flow from the inlet's area.

Q = v A, with a time-mean velocity v of 20 cm/s over the lumen (cross-sectional mean). Large and
medium human arteries carry their flow at about that velocity, whatever their size:

* cardiac output, 5-6 L/min (83-100 mL/s), through an ascending aorta of 4-5 cm^2;
* a common carotid artery, 6.0 +- 1.3 mL/s (Holdsworth et al. 1999, Physiol Meas 20:219),
  through about 0.3 cm^2 (6 mm across);
* an internal carotid artery, about 4 mL/s (250 mL/min; Zarrinkoob et al. 2015, J Cereb Blood
  Flow Metab 35:648), through about 0.2 cm^2 (5 mm across).

A fixed cardiac output instead puts 5 L/min into a cerebral tree (issue 14: 3.5-11 m/s mean
velocity, 471 mmHg mean inlet pressure). Small distal arteries (the MCA and beyond) run faster
(30-60 cm/s), so this law errs low there, never by an order of magnitude. Self-contained (the
network builders call it; no geometry import).
"""
from __future__ import annotations

import math

from rom2fmu.errors import InputError

MEAN_INLET_VELOCITY_CM_S = 20.0
"""Time-mean, cross-section-mean velocity of the default inflow [cm/s] (sources above)."""


def physiological_mean_inflow_ml_s(inlet_area_cm2: float) -> float:
    """Mean inflow [mL/s] of a vessel whose inlet lumen area is ``inlet_area_cm2`` [cm^2]:
    ``MEAN_INLET_VELOCITY_CM_S`` times the area (see the module docstring for the law and its
    sources)."""
    try:
        area = float(inlet_area_cm2)
    except (TypeError, ValueError):
        area = math.nan
    if not (math.isfinite(area) and area > 0):
        raise InputError(f"inlet area {inlet_area_cm2!r} cm^2: the default inflow needs a positive, finite inlet "
                         "area; check the inlet cap (inlet=) or give the inflow (inflow=)")
    return MEAN_INLET_VELOCITY_CM_S * area
