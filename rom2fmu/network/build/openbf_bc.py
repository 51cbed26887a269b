"""openBF's boundary conditions and walls as rom2fmu's: ``rom2fmu convert-bc``.

An openBF network file (YAML, SI; ``rom2fmu.oned.openbf`` reads it) holds the inflow (its
``inlet_file``: t [s], Q [m^3/s]), a three-element Windkessel per outlet vessel (R1, R2
[Pa s/m^3], Cc [m^3/Pa]) and each vessel's wall (E [Pa], h0 and R0 [m] at zero pressure).
The converter writes the inflow and the Windkessels as rom2fmu's boundary-condition file
(docs/boundary-conditions.md, CGS: mL/s, dyn s/cm^5, cm^5/dyn), one outlet per outlet vessel
named by its ``label`` (the cap names of a surface of the network must be those labels), and
returns the walls as the Eh/r [dyn/cm^2] the options ``material="linear", ehr=`` take:
openBF's tube law P = 4/3 sqrt(pi) E h0 / A0 (sqrt(A) - sqrt(A0)) is the LINEAR law with
k1 = 4/3 E h0 / R0 = 4/3 Eh/r, the builders' k1 for Eh/r = E h0 / R0.

R1 is the Windkessel's proximal resistance Rp, Cc its capacitance C, R2 the distal Rd; the
distal pressure is 0 (openBF's outlets drain to zero pressure).
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

from rom2fmu.atomic import write_text_atomic
from rom2fmu.errors import InputError
from rom2fmu.network.build.conditions import RCR, Inflow, check_outlet
from rom2fmu.network.build.simvascular import inflow_from_samples
from rom2fmu.oned.openbf import C_SI, M, PA, R_SI, load_openbf


@dataclass(frozen=True)
class Wall:
    """One vessel's wall: ``label``, zero-pressure radius [cm] and Eh/r = E h0 / R0 [dyn/cm^2]."""

    label: str
    radius_cm: float
    eh_over_r: float


@dataclass(frozen=True)
class OpenBFConditions:
    """What an openBF file says about boundaries and walls, in CGS.

    Attributes:
        inflow: the inlet flow [mL/s], positive into the model, as openBF's file gives it.
        outlets: outlet vessel label -> its Windkessel.
        walls: every vessel's wall, in the file's order.
        density: blood density [g/cm^3]; viscosity: blood viscosity [P].
        source: the openBF file.
    """

    inflow: Inflow
    outlets: dict[str, RCR]
    walls: tuple[Wall, ...]
    density: float
    viscosity: float
    source: str


def read_openbf_conditions(path: str | os.PathLike[str]) -> OpenBFConditions:
    """The inflow, Windkessels and walls of an openBF YAML file (its inlet file beside it), CGS.

    Outlet vessels (whose end node starts no vessel) need a three-element Windkessel (``outlet:
    wk3`` or no ``outlet`` key, with R1, R2, Cc); walls are returned for vessels that give E,
    h0 and a radius (R0, else the proximal Rp), the rest have none (openBF computes their
    thickness itself)."""
    spec = load_openbf(path)
    inflow = inflow_from_samples(list(spec.inlet[:, 0]), list(spec.inlet[:, 1] * M ** 3), f"{path}: inlet_file",
                                 "positive")
    sources = {v.get("sn") for v in spec.vessels}
    outlets, walls = {}, []
    for k, v in enumerate(spec.vessels):
        label = str(v.get("label", f"v{k}"))
        if v.get("tn") not in sources:
            kind = str(v.get("outlet", "wk3"))
            missing = [key for key in ("R1", "R2", "Cc") if key not in v]
            if kind != "wk3" or missing:
                raise InputError(f"{path}: vessel {label}: outlet {kind!r}"
                                 + (f" without {', '.join(missing)}" if missing else "")
                                 + ": only three-element Windkessels (outlet: wk3 with R1, R2, Cc) are converted; "
                                 "give them, or write that outlet in the BC file by hand")
            outlets[label] = check_outlet(RCR(v["R1"] * R_SI, v["Cc"] * C_SI, v["R2"] * R_SI), f"{path}: network: {label}")
        radius = v.get("R0", v.get("Rp"))
        if radius is not None and "E" in v and "h0" in v:
            walls.append(Wall(label, radius * M, v["E"] * PA * v["h0"] / radius))
    return OpenBFConditions(inflow, outlets, tuple(walls), spec.density_g_cm3, spec.viscosity_poise, str(path))


def build_keywords(conditions: OpenBFConditions) -> str:
    """The build options of the file's blood and walls as ``keyword=value`` (the CLI shows them
    as flags); one Eh/r when all vessels share it, else the values to choose from."""
    values = sorted({w.eh_over_r for w in conditions.walls})
    blood = f"density={conditions.density!r} viscosity={conditions.viscosity!r} material=linear"
    if not values:
        return f"{blood} ehr=<the walls' Eh/r: the file gives no h0, openBF computes it from the radius>"
    if len(values) == 1:
        return f"{blood} ehr={values[0]!r}"
    return f"{blood} ehr=<one of {', '.join(repr(v) for v in values)}> (the vessels' walls differ)"


def bc_file_text(conditions: OpenBFConditions) -> str:
    """rom2fmu's boundary-condition file (YAML, CGS) of the converted conditions; the walls
    and their build options as comments. Numbers are written with all their digits."""
    q = conditions.inflow
    lines = [f"# rom2fmu boundary conditions converted from the openBF file {Path(conditions.source).name}",
             "# (SI -> CGS: Q m^3/s * 1e6 -> mL/s; R Pa s/m^3 * 1e-5 -> dyn s/cm^5; C m^3/Pa * 1e5 -> cm^5/dyn)",
             "# walls (zero-pressure radius R0, Eh/r = E h0 / R0; openBF's law is LINEAR, k1 = 4/3 Eh/r):"]
    lines += [f"#   {w.label}: R0 {w.radius_cm!r} cm, Eh/r {w.eh_over_r!r} dyn/cm^2" for w in conditions.walls]
    lines += [f"# build options: {build_keywords(conditions)}",
              "pressure_unit: dyn/cm2",
              "inflow:",
              f"  t: [{', '.join(repr(float(x)) for x in q.t_s)}]",
              f"  Q: [{', '.join(repr(float(x)) for x in q.q_ml_s)}]",
              "  sign: positive",
              "outlets:"]
    for cap, bc in conditions.outlets.items():
        lines.append(f"  {json.dumps(cap)}: {{type: RCR, Rp: {bc.Rp!r}, C: {bc.C!r}, Rd: {bc.Rd!r}, Pd: {bc.Pd!r}}}")
    return "\n".join(lines) + "\n"


def convert_openbf(path: str | os.PathLike[str], output: str | os.PathLike[str]) -> OpenBFConditions:
    """Write the boundary conditions of openBF file ``path`` as rom2fmu's YAML file ``output``
    (atomically) and return what was converted."""
    if Path(output).suffix.lower() not in (".yaml", ".yml"):
        raise InputError(f"output={output}: the converted file is YAML; give a name ending .yaml or .yml",
                         option="output")
    conditions = read_openbf_conditions(path)
    if not conditions.outlets:
        raise InputError(f"{path}: network: no outlet vessel with a Windkessel (R1, R2, Cc); nothing to convert")
    write_text_atomic(output, bc_file_text(conditions))
    return conditions
