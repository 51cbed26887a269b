"""Stenoses along a branch: throats of the lumen area and their Young-Tsai factors.

Used by ``segments`` (automatic mode); see ``../shared/docs/rom-pipeline.md`` section 5 for
the reference's rule, which ``detect_stenoses(reference_pairing=True)`` reproduces.
"""
from __future__ import annotations

import numpy as np
from scipy.signal import argrelextrema, peak_prominences

# A throat counts as a stenosis only if the lumen narrows by more than this fraction of the
# area on both sides (its prominence). Slicing generated uniform tubes (marching cubes down to
# 2.5 cells per radius, oblique to the grid) gives area wiggles of at most 0.9 % peak to peak
# and single throats of 0.7 %; real segmentations are rougher. 5 % is well above both, and
# what it drops carries no loss worth modelling: f a_0^2 = (1/0.95 - 1)^2 = 0.003, against
# 2.25 for the demo's 60 % stenosis.
STENOSIS_MIN_AREA_REDUCTION = 0.05


def stenosis_factor(a_healthy: np.ndarray | float, a_stenosis: np.ndarray | float) -> np.ndarray:
    """f = (a_0/a_s - 1)^2 / a_0^2 [1/cm^4] for healthy area a_0 and stenosis area a_s [cm^2].

    The expression equals (a_0 - a_s)^2 / (a_0 a_s)^2 and is symmetric in its arguments, so
    the reference's swapped naming gives the same numbers.
    """
    a0 = np.asarray(a_healthy, dtype=float)
    a_s = np.asarray(a_stenosis, dtype=float)
    return (a0 / a_s - 1.0) ** 2 / a0**2


def detect_stenoses(area_cm2: np.ndarray, reference_pairing: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Stenoses along a branch: sample indices of their throats and their factors f [1/cm^4].

    Throats are the relative minima of the area (``argrelextrema(A, np.less)``). The healthy
    area of each is the smaller of the largest areas on either side of it, each side reaching
    to the neighbouring throat or the branch end: the flow re-expands only as far as the lumen
    does, so a taper with small wiggles gives small f, while a narrowing between wider parts
    gives the full Young-Tsai factor. Throats that narrow the lumen by no more than
    ``STENOSIS_MIN_AREA_REDUCTION`` of the area either side of them (up to a deeper throat or the
    branch end) are slicing noise and dropped. With ``reference_pairing`` the pairing is the reference's:
    minima and relative maxima paired in order, after dropping the last minimum when there
    are more minima, or the first maximum when there are more maxima (where plateaus break the
    alternation and the counts differ by more, the extra ones; the reference crashes). That rule gives an
    isolated narrowing in an otherwise smooth branch (one minimum, no interior maximum)
    f = 0, which is why it is not the default.
    """
    i_min = argrelextrema(area_cm2, np.less)[0]
    if not reference_pairing and len(i_min):  # drop the slicing noise first (the reference keeps it)
        prominence = peak_prominences(-area_cm2, i_min)[0]
        i_min = i_min[prominence > STENOSIS_MIN_AREA_REDUCTION * (area_cm2[i_min] + prominence)]
    if reference_pairing:
        i_max = argrelextrema(area_cm2, np.greater)[0]
        if len(i_min) > len(i_max):
            i_min = i_min[:len(i_max)]
        elif len(i_max) > len(i_min):
            i_max = i_max[len(i_max) - len(i_min):]
        return i_min, stenosis_factor(area_cm2[i_max], area_cm2[i_min])
    bounds = np.concatenate([[0], i_min, [len(area_cm2) - 1]])
    before = [area_cm2[a:b + 1].max() for a, b in zip(bounds[:-2], bounds[1:-1])]
    after = [area_cm2[a:b + 1].max() for a, b in zip(bounds[1:-1], bounds[2:])]
    healthy = np.minimum(before, after)
    return i_min, stenosis_factor(healthy, area_cm2[i_min])
