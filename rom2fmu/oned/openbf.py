"""openBF network files (YAML, SI units) as :class:`OneDModel` (CGS) for the 1D benchmark.

Boileau et al. 2015 give their cases as openBF inputs: vessels with length L, radius R0
and wall thickness h0 [m] at zero transmural pressure, Young's modulus E [Pa], velocity
profile exponent gamma, and three-element Windkessel outlets R1, R2 [Pa s/m^3], Cc
[m^3/Pa]; the inlet file holds (t [s], Q [m^3/s]). Their tube law
P = beta (sqrt(A) - sqrt(A0)), beta = 4/3 sqrt(pi) E h0 / A0, is the LINEAR law with
k1 = 4/3 E h0 / R0 and pref = 0. Conversion: 1 Pa = 10 barye, 1 m = 100 cm,
R: 1 Pa s/m^3 = 1e-5 barye s/cm^3, C: 1 m^3/Pa = 1e5 cm^3/barye. openBF's momentum equation
has the convective flux Q^2/A (coefficient 1) and the friction -2 (gamma + 2) pi nu Q/A of the
profile exponent gamma (openBF's ``solver.jl``); the materials say so through
``flux_coefficient = 1``.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rom2fmu.errors import InputError
from rom2fmu.textfile import read_text
from rom2fmu.oned.model import DataTable, Joint, Material, Node, OneDModel, Segment, SolverOptions

PA = 10.0            # barye per Pa
M = 100.0            # cm per m
R_SI = PA / M ** 3   # barye s/cm^3 per Pa s/m^3
C_SI = M ** 3 / PA   # cm^3/barye per m^3/Pa


#: vessel keys whose values are names or switches, not numbers
TEXT_KEYS = ("label", "sn", "tn", "inlet_impedance_matching", "outlet", "inlet")


@dataclass(frozen=True)
class OpenBFSpec:
    """An openBF network file as read: ``vessels`` with numbers as floats (SI) and the names
    and switches of ``TEXT_KEYS`` as given; ``blood`` (rho [kg/m^3], mu [Pa s]); ``inlet`` the
    inlet file's (t [s], Q [m^3/s]) rows; ``name`` the project name."""

    path: Path
    name: str
    blood: dict[str, float]
    vessels: list[dict[str, Any]]
    inlet: np.ndarray

    @property
    def density_g_cm3(self) -> float:
        return self.blood["rho"] / 1000.0

    @property
    def viscosity_poise(self) -> float:
        return self.blood["mu"] * PA


def _number(path: Path, where: str, value: Any) -> float:
    # PyYAML reads numbers like 700.0e3 (no exponent sign) as strings: convert explicitly
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{path}: {where}: {value!r} is not a number; give a number (SI)") from None
    if not math.isfinite(number):
        raise InputError(f"{path}: {where}: {value!r} is not finite; give a finite number (SI)")
    return number


def load_openbf(path: str | os.PathLike[str]) -> OpenBFSpec:
    """The network, blood and inflow of an openBF YAML file. The inlet file is its
    ``inlet_file``, beside it; without one, openBF's ``<project_name>_inlet.dat``."""
    import yaml

    path = Path(path)
    expected = "give the YAML with blood, network and inlet_file and the inlet file beside it"
    text = read_text(path, "the openBF network", "an openBF network YAML file")
    try:
        spec = yaml.safe_load(text)
    except yaml.YAMLError as err:
        detail = " ".join(str(err).split())
        raise InputError(f"{path}: not a readable openBF network (YAML: {detail}); {expected}") from None
    if not isinstance(spec, dict) or not isinstance(spec.get("network"), list) or not isinstance(spec.get("blood"), dict):
        raise InputError(f"{path}: not an openBF network (no blood and network list); {expected}")
    name = str(spec.get("project_name", path.stem))
    inlet_path = path.parent / str(spec.get("inlet_file", f"{name}_inlet.dat"))
    try:
        inlet = np.loadtxt(inlet_path, ndmin=2)
    except (OSError, ValueError) as err:
        detail = " ".join(str(err).split())
        raise InputError(f"{inlet_path}: cannot read the inlet file of {path.name} ({detail}); give two "
                         "columns t [s], Q [m^3/s]") from None
    if inlet.shape[1] < 2 or len(inlet) < 2 or not np.all(np.isfinite(inlet)):
        raise InputError(f"{inlet_path}: the inlet file needs at least two finite rows t [s], Q [m^3/s]")
    vessels = []
    for k, v in enumerate(spec["network"]):
        if not isinstance(v, dict):
            raise InputError(f"{path}: network: entry {k + 1} is not a vessel (a mapping of its keys)")
        label = v.get("label", f"v{k}")
        vessels.append({key.replace(" ", "_"): (val if key in TEXT_KEYS else _number(path, f"vessel {label}: {key}", val))
                        for key, val in v.items()})
    blood = {key: _number(path, f"blood: {key}", blood_value) for key, blood_value in spec["blood"].items()}
    missing = [key for key in ("rho", "mu") if key not in blood]
    if missing:
        raise InputError(f"{path}: blood: no {', '.join(missing)}; give rho [kg/m^3] and mu [Pa s]")
    return OpenBFSpec(path, name, blood, vessels, inlet)


def read_openbf(path: str | os.PathLike[str], dt_s: float = 1e-4, cycles: int = 10,
                elements_per_cm: float = 10.0, save_dt_s: float = 1e-3, stabilization: bool = False,
                newton_tol: float = 1e-6) -> OneDModel:
    """Model of an openBF YAML file (the inlet file beside it); time step, cycles, mesh
    density and saving interval chosen by the caller. Segment order: the inlet vessel first.
    Vessels need R0 and h0 (uniform, with the wall given): tapered vessels (Rp, Rd) and
    openBF's wall thickness computed from the radius are not read."""
    spec = load_openbf(path)
    path, vessels, inlet = spec.path, spec.vessels, spec.inlet
    for v in vessels:
        missing = [key for key in ("L", "E", "R0", "h0") if key not in v]
        if missing:
            raise InputError(f"{path}: vessel {v.get('label', '?')}: no {', '.join(missing)}; this 1D reader takes "
                             "uniform vessels with their wall (R0, h0, E, L); `rom2fmu convert-bc` reads the "
                             "boundary conditions of any openBF file")
    rho, mu = spec.density_g_cm3, spec.viscosity_poise
    sources = {v["sn"] for v in vessels}
    targets = {v["tn"] for v in vessels}
    roots = [v for v in vessels if v["sn"] not in targets]
    if len(roots) != 1:
        raise InputError(f"{path}: network: {len(roots)} inlet vessels; openBF cases have one inlet")
    ordered = roots + [v for v in vessels if v is not roots[0]]
    model = OneDModel(name=spec.name + "_", source=str(path))
    for name in dict.fromkeys(str(v[end]) for v in ordered for end in ("sn", "tn")):
        model.nodes.append(Node(name, 0.0, 0.0, 0.0))
    for k, v in enumerate(ordered):
        name = v.get("label", f"v{k}")
        length = v["L"] * M
        r0 = v["R0"] * M
        # openBF's momentum flux is Q^2/A (flat profile) and its friction 2 (gamma + 2) pi nu Q/A,
        # the model of the Boileau et al. 2015 benchmark
        mat = Material(name=f"mat_{name}", kind="LINEAR", density_g_cm3=rho, viscosity_poise=mu, pref_barye=0.0,
                       zeta=float(v.get("gamma_profile", 9)), k1=4.0 / 3.0 * v["E"] * PA * v["h0"] / v["R0"],
                       flux_coefficient=1.0)
        model.materials[mat.name] = mat
        n_el = max(2, 2 * math.ceil(length * elements_per_cm / 2.0))  # even: a node at mid-length
        outlet, table = "NOBOUND", "NONE"
        if v["tn"] not in sources:
            if "R1" not in v:
                raise InputError(f"{path}: vessel {name}: an outlet without R1, R2, Cc; only Windkessel outlets are read")
            table = f"rcr_{name}"
            model.tables[table] = DataTable(table, (0.0, 0.0, 0.0),
                                            (v["R1"] * R_SI, v["Cc"] * C_SI, v["R2"] * R_SI))
            outlet = "RCR"
        area = math.pi * r0 ** 2
        model.segments.append(Segment(name=name, id=k, length_cm=length, n_elements=n_el, in_node=str(v["sn"]),
                                      out_node=str(v["tn"]), area_in_cm2=area, area_out_cm2=area, q0_ml_s=0.0,
                                      material=mat.name, outlet=outlet, outlet_table=table))
    ids = {v["label"] if "label" in v else f"v{k}": k for k, v in enumerate(ordered)}
    for node in sorted(targets & sources):
        ins = tuple(ids[v.get("label")] for v in ordered if v["tn"] == node)
        outs = tuple(ids[v.get("label")] for v in ordered if v["sn"] == node)
        model.joints.append(Joint(f"J{node}", str(node), ins, outs))
    period = float(inlet[-1, 0])
    model.tables["inflow"] = DataTable("inflow", tuple(inlet[:, 0]), tuple(inlet[:, 1] * M ** 3))
    save_every = max(1, round(save_dt_s / dt_s))
    model.options = SolverOptions(dt_s=dt_s, save_every=save_every, n_steps=round(cycles * period / dt_s),
                                  quad_points=2, inlet_table="inflow", inlet_type="FLOW", newton_tol=newton_tol,
                                  conservative=True, stabilization=stabilization)
    return model
