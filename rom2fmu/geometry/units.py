"""Length units of input geometry: the units rom2fmu knows, and the unit inferred from a surface.

Everything downstream of reading is in cm. A surface file carries no unit, so when the user
names none it is inferred from the size of the model's vessels: each candidate unit gives
the caps a size in cm, and a unit is plausible when those sizes are human blood vessels
(ranges below). The file units m, cm, mm and um are a factor of 10 to 100 apart, while each
range spans about a decade and a half, so only cm and mm can both be plausible, and then only
for a largest cap radius of 1.25-2.5 in file units (an aorta in cm, or a cerebral or coronary
artery in mm): that case is refused with the fix (``units=``), never guessed.

Ranges [cm] (human vessels as image-based models include them):

* largest cap radius 0.125-2.5: the main vessel of a model runs from a middle cerebral
  artery's M1 segment or a proximal coronary artery (about 2.5-4 mm across, the smallest that
  are the largest vessel of a model in practice) to an aneurysmal ascending aorta (about 5 cm
  across, the largest human vessel);
* smallest cap radius 0.01-2.5: clinical CT and MR (voxels of 0.2-0.5 mm) resolve no vessel
  much thinner than 0.2 mm across;
* cap span (the largest distance between two cap centroids, a lower bound of the longest vessel
  path) 0.5-200 cm: a short arterial segment up to a whole-body arterial tree.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rom2fmu.errors import InputError

#: Length units of input files and their factor to cm.
LENGTH_UNITS_TO_CM: dict[str, float] = {"m": 100.0, "cm": 1.0, "mm": 0.1, "um": 1.0e-4}

LARGEST_CAP_RADIUS_CM = (0.125, 2.5)
SMALLEST_CAP_RADIUS_CM = (0.01, 2.5)
CAP_SPAN_CM = (0.5, 200.0)


def unit_scale_to_cm(units: str, where: str) -> float:
    """Factor turning lengths in ``units`` (m, cm, mm or um) into cm."""
    try:
        return LENGTH_UNITS_TO_CM[units]
    except KeyError:
        known = ", ".join(repr(u) for u in LENGTH_UNITS_TO_CM)
        raise InputError(f"{where}: units {units!r} unknown; use one of {known}") from None


@dataclass(frozen=True)
class CapSizes:
    """The sizes the unit is judged by, in the file's unit.

    Attributes:
        largest_radius, smallest_radius: equivalent radii sqrt(A/pi) of the largest and the
            smallest cap.
        span: the largest distance between two cap centroids.
    """

    largest_radius: float
    smallest_radius: float
    span: float

    @classmethod
    def of(cls, radii: np.ndarray, centroids: np.ndarray) -> "CapSizes":
        """From the caps' equivalent radii (k,) and centroids (k, 3), in file units."""
        radii = np.asarray(radii, dtype=float)
        c = np.asarray(centroids, dtype=float)
        span = float(np.linalg.norm(c[:, None] - c[None], axis=2).max()) if len(c) > 1 else 0.0
        return cls(float(radii.max()), float(radii.min()), span)

    def problems_in(self, unit: str) -> list[str]:
        """What is implausible about these sizes read in ``unit`` (empty if nothing)."""
        f = LENGTH_UNITS_TO_CM[unit]
        out = []
        for what, value, (lo, hi) in (("largest cap radius", self.largest_radius, LARGEST_CAP_RADIUS_CM),
                                      ("smallest cap radius", self.smallest_radius, SMALLEST_CAP_RADIUS_CM),
                                      ("cap span", self.span, CAP_SPAN_CM)):
            if not lo <= value * f <= hi:
                out.append(f"{what} {value * f:.3g} cm outside {lo:g}-{hi:g} cm")
        return out

    def plausible_units(self) -> list[str]:
        """The units in which every size is a human vessel's."""
        return [u for u in LENGTH_UNITS_TO_CM if not self.problems_in(u)]

    def describe(self, unit: str) -> str:
        return (f"largest cap radius {self.largest_radius:.3g} {unit}, smallest {self.smallest_radius:.3g} {unit}, "
                f"caps up to {self.span:.3g} {unit} apart")


@dataclass(frozen=True)
class LengthUnit:
    """The unit of a surface's coordinates and how it was decided.

    Attributes:
        name: m, cm, mm or um.
        to_cm: factor to cm.
        inferred: True when inferred from the geometry, False when given.
        line: one line for the user saying which unit and why.
    """

    name: str
    to_cm: float
    inferred: bool
    line: str


def infer_length_unit(sizes: CapSizes, source: str) -> LengthUnit:
    """The unique unit in which ``sizes`` are human vessels (see the module docstring).

    Raises:
        InputError: no unit or more than one is plausible; the message names both readings
            and the fix (``units=``, ``--units`` on the command line).
    """
    plausible = sizes.plausible_units()
    if len(plausible) == 1:
        unit = plausible[0]
        return LengthUnit(unit, LENGTH_UNITS_TO_CM[unit], True,
                          f"units: {unit}, inferred from the geometry ({sizes.describe(unit)}); "
                          "give units= to override")
    if plausible:
        readings = " or ".join(f"{sizes.largest_radius:.3g} {u}" for u in plausible)
        raise InputError(
            f"{source}: length unit ambiguous: the largest cap radius is {readings}, both plausible vessels; "
            f"give the unit: units={' or units='.join(plausible)}"
        )
    best = min(LENGTH_UNITS_TO_CM, key=lambda u: len(sizes.problems_in(u)))
    raise InputError(
        f"{source}: no length unit makes this a human vessel model ({sizes.describe('file units')}; "
        f"as {best}: {'; '.join(sizes.problems_in(best))}); give the unit: units=m|cm|mm|um"
    )


def given_length_unit(unit: str, sizes: CapSizes | None, source: str) -> tuple[LengthUnit, list[str]]:
    """The unit the user gave, and a warning when the model's sizes are implausible in it
    (naming the plausible unit, if one is)."""
    scale = unit_scale_to_cm(unit, f"{source}: units=")
    warnings = []
    if sizes is not None and sizes.problems_in(unit):
        better = sizes.plausible_units()
        fix = f"if the file is in {better[0]}, give units={better[0]}" if len(better) == 1 else "check units="
        warnings.append(f"{source}: with units={unit} the model is implausible for human blood vessels "
                        f"({'; '.join(sizes.problems_in(unit))}); {fix}")
    return LengthUnit(unit, scale, False, f"units: {unit}, as given"), warnings
