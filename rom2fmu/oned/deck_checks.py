"""Checks of an svOneDSolver deck's values as it is read: names, physical signs, options.

Each check raises ``InputError`` naming the file, the line, the card and the fix.
"""
from __future__ import annotations

from rom2fmu.errors import InputError
from rom2fmu.oned.model import INLET_TYPES, LOSS_TYPES, OUTLET_TYPES, OneDModel


class Where:
    """File name and line number for error messages."""

    def __init__(self, source: str) -> None:
        self.source = source
        self.line = 0

    def error(self, item: str, what: str, fix: str) -> InputError:
        return InputError(f"{self.source}: line {self.line}: {item}: {what}; {fix}")


def check_segment(where: Where, f: dict) -> None:
    item = f"SEGMENT {f['name']}"
    if f["length_cm"] <= 0 or f["n_elements"] < 1:
        raise where.error(item, "length and number of elements must be positive", "give the length in cm and at least 1 element")
    if f["area_in_cm2"] <= 0 or f["area_out_cm2"] <= 0:
        raise where.error(item, "areas must be positive", "give the inlet and outlet lumen areas in cm^2")
    if f["loss"] not in LOSS_TYPES:
        raise where.error(item, f"loss type '{f['loss']}' is not supported", "use NONE or STENOSIS")
    if f["outlet"] not in OUTLET_TYPES:
        raise where.error(item, f"outlet condition '{f['outlet']}' is not supported",
                          "use one of " + ", ".join(OUTLET_TYPES))


def is_safe_file_part(name: str) -> bool:
    """Whether ``name`` may be part of an output file name (``<MODEL><segment>_flow.dat``):
    letters, digits and ``_ . + -``, not starting with ``.`` or ``-``, at most 100 characters;
    so no path separator, no ``..``, nothing a file system or shell treats specially."""
    return (0 < len(name) <= 100 and name[0] not in ".-"
            and all(c.isalnum() or c in "_.+-" for c in name))


SAFE_NAME_FIX = "use letters, digits and _ . + - only (not first: . or -), at most 100 characters"


def check_file_part(where: Where, item: str, name: str) -> None:
    if not is_safe_file_part(name):
        raise where.error(item, f"name {name!r} is not a safe file-name part (it names the output files)",
                          SAFE_NAME_FIX)


def check_material(where: Where, name: str, kind: str, f: dict) -> None:
    item = f"MATERIAL {name}"
    if f["density_g_cm3"] <= 0 or f["viscosity_poise"] < 0:
        raise where.error(item, "density must be positive and viscosity not negative",
                          "give density in g/cm^3 (blood 1.06) and viscosity in poise (blood 0.04)")
    if f["zeta"] < 0:
        raise where.error(item, f"velocity-profile exponent zeta {f['zeta']:g} is negative",
                          "give zeta >= 0 (2 is Poiseuille's profile, 9 a flatter one)")
    if kind == "OLUFSEN" and (f["k1"] < 0 or f["k3"] < 0 or f["k1"] + f["k3"] <= 0):
        raise where.error(item, "the wall stiffness 4/3 (k1 exp(k2 r0) + k3) is not positive",
                          "give k1 >= 0 and k3 >= 0 in barye, not both 0 (e.g. 2e7 -22.53 8.65e5)")
    if kind != "OLUFSEN" and f["k1"] <= 0:
        raise where.error(item, f"wall stiffness k1 {f['k1']:g} is not positive", "give k1 in barye, e.g. 1e7")


#: outlet type -> (table rows that must be positive, row names), rows as the deck orders them
_POSITIVE_ROWS = {"RESISTANCE": ((0,), "R"), "RCR": ((0, 1, 2), "Rp C Rd"),
                  "CORONARY": ((0, 1, 4), "Ra1 Ra2 Ca Cc Rv1")}


def check_outlet_values(model: OneDModel, where: Where, table_lines: dict[str, int]) -> None:
    """Resistances and capacitances of the outlet tables: positive (Ca, Cc: not negative)."""
    for seg in model.segments:
        if seg.outlet not in _POSITIVE_ROWS:
            continue
        rows, names = _POSITIVE_ROWS[seg.outlet]
        values = model.tables[seg.outlet_table].values
        bad = [k for k in rows if values[k] <= 0] + ([k for k in (2, 3) if values[k] < 0] if seg.outlet == "CORONARY" else [])
        if bad:
            where.line = table_lines[seg.outlet_table]
            label = names.split()[bad[0]]
            raise where.error(f"DATATABLE {seg.outlet_table}", f"{seg.outlet} {label} = {values[bad[0]]:g} for "
                              f"segment {seg.name} is not positive",
                              f"give the rows {names} in CGS, resistances and capacitances above 0")


def check_options(where: Where, f: dict) -> None:
    if f["dt_s"] <= 0 or f["save_every"] < 1 or f["n_steps"] < 1:
        raise where.error("SOLVEROPTIONS", "time step, save interval and step count must be positive",
                          "write e.g. 'SOLVEROPTIONS 0.001 10 1000 2 INFLOW FLOW 1e-6 1 1'")
    if not 1 <= f["quad_points"] <= 8:
        raise where.error("SOLVEROPTIONS", f"{f['quad_points']} quadrature points", "use 1 to 8 (2 is usual)")
    if f["inlet_type"] not in INLET_TYPES:
        raise where.error("SOLVEROPTIONS", f"inlet type '{f['inlet_type']}' is not supported", "use FLOW or PRESSURE_WAVE")
    if f["newton_tol"] <= 0:
        raise where.error("SOLVEROPTIONS", "the Newton tolerance must be positive", "write e.g. 1e-6")
