"""Build the 0D svZeroDSolver network of a segmented tree (the 1D model: ``oned_builder.py``).

``zerod_network`` takes a ``SegmentedTree`` (geometry in cm) and ``BoundaryConditions`` (CGS,
keyed by cap name) and returns plain data, a JSON-ready dict. Element values follow
``../shared/docs/rom-pipeline.md`` section 6, per segment of length l with end areas A_in, A_out:

    r = (sqrt(A_in/pi) + sqrt(A_out/pi)) / 2
    R_poiseuille = 8 pi mu int ds / A(s)^2    L = rho l / (pi r^2)
    C = 3 l pi r^2 / (2 Eh/r)                 stenosis_coefficient = Kt rho / 2 * f, Kt = 1.52

with Eh/r = k1 exp(k2 r) + k3 (Olufsen) or a constant (linear). The resistance is integrated
along the sampled lumen; the reference's 8 mu l / (pi r^4) equals it for a uniform tube, but
overstates a stenosis segment that carries its throat area over its whole length (3.7 times
on the built-in stenosed tube, where the cut falls at rounding-level area minima). Cap names are kept: each
outlet condition's ``bc_name`` is its cap's name, the inflow is ``INFLOW``, and the top-level
key ``_rom2fmu_caps`` maps every cap to its vessel end (solvers ignore keys starting with ``_``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from rom2fmu import physics
from rom2fmu.errors import InputError
from rom2fmu.geometry.segments import Segment, SegmentedTree
from rom2fmu.network.build.conditions import RCR, BoundaryConditions, Coronary, Inflow, Resistance

INFLOW_NAME = "INFLOW"


@dataclass(frozen=True)
class Blood:
    """Blood properties: density [g/cm^3] and dynamic viscosity [P = g/(cm s)]."""

    density: float = physics.BLOOD_DENSITY
    viscosity: float = physics.BLOOD_VISCOSITY

    def __post_init__(self) -> None:
        for name in ("density", "viscosity"):
            check_positive(name, getattr(self, name))


def check_positive(keyword: str, value: float) -> None:
    """An ``InputError`` naming ``keyword=`` unless ``value`` is a finite positive number."""
    try:
        ok = not isinstance(value, bool) and math.isfinite(value) and value > 0
    except TypeError:
        ok = False
    if not ok:
        raise InputError(f"{keyword}={value}: must be a finite positive number", option=keyword)


#: wall laws of the builders (the 1D deck's MATERIAL types in lower case)
MATERIAL_KINDS = ("olufsen", "linear", "small_displacement")


@dataclass(frozen=True)
class Material:
    """Wall stiffness Eh/r [dyn/cm^2] as a function of the radius.

    ``kind`` "olufsen": Eh/r = k1 exp(k2 r) + k3 (k1, k3 in dyn/cm^2, k2 in 1/cm; defaults are
    the paper's 1e7, -20, 1e7); ``kind`` "linear": Eh/r = ``ehr``, on the branches that
    ``branch_ehr`` lists (BranchId, Eh/r) their own value;
    "small_displacement": the same wall, in 1D with the area linear in pressure and the fluid
    on the reference section (the kinematics of a coupled-momentum 3D FSI; in 0D the same as
    "linear", whose capacitor is that law's compliance).
    """

    kind: str = "olufsen"
    k1: float = 1.0e7
    k2: float = -20.0
    k3: float = 1.0e7
    ehr: float = 1.0e6
    branch_ehr: tuple[tuple[int, float], ...] = ()

    def __post_init__(self) -> None:
        if self.kind not in MATERIAL_KINDS:
            raise InputError(f"material={self.kind!r}: unknown; use one of {', '.join(MATERIAL_KINDS)}",
                             option="material")
        for name in ("k1", "k2", "k3"):
            if not math.isfinite(getattr(self, name)):
                raise InputError(f"{name}={getattr(self, name)}: must be finite", option=name)
        check_positive("ehr", self.ehr)
        for _, value in self.branch_ehr:
            check_positive("branch_ehr", value)
        if self.branch_ehr and self.kind == "olufsen":
            raise InputError("branch_ehr= sets a constant Eh/r per branch: give material=linear or "
                             "material=small_displacement with it (Olufsen's Eh/r follows the radius)",
                             option="branch_ehr")
        if self.kind == "olufsen" and (self.k1 < 0 or self.k3 <= 0):
            raise InputError(f"k1={self.k1:g}, k3={self.k3:g}: Olufsen's wall needs k1 >= 0 and k3 > 0 "
                             "(Eh/r = k1 exp(k2 r) + k3 stays positive)", option="k3" if self.k3 <= 0 else "k1")

    def eh_over_r(self, r_cm: float, branch: int | None = None) -> float:
        """Eh/r [dyn/cm^2] at radius ``r_cm`` [cm] on ``branch`` (``branch_ehr`` where it names it)."""
        if self.kind != "olufsen":
            return dict(self.branch_ehr).get(branch, self.ehr)
        return physics.olufsen_eh_over_r(r_cm, self.k1, self.k2, self.k3)


def mean_radius_cm(seg: Segment) -> float:
    """r = (sqrt(A_in/pi) + sqrt(A_out/pi)) / 2 [cm]."""
    return 0.5 * (math.sqrt(seg.area_in_cm2 / math.pi) + math.sqrt(seg.area_out_cm2 / math.pi))


def vessel_values(seg: Segment, blood: Blood, material: Material) -> dict[str, float]:
    """svZeroDSolver ``BloodVessel`` values of one segment (CGS)."""
    r = mean_radius_cm(seg)
    length = seg.length_cm
    return {
        # integrated along the sampled lumen (see segments.poiseuille_integral), not 8 mu l / (pi r^4)
        "R_poiseuille": 8.0 * math.pi * blood.viscosity * seg.poiseuille_integral_per_cm3,
        "C": physics.capacitance(length, r, material.eh_over_r(r, seg.branch)),
        "L": physics.inductance(blood.density, length, r),
        "stenosis_coefficient": physics.stenosis_coefficient(blood.density, seg.stenosis_factor),
    }


def check_conditions(tree: SegmentedTree, bcs: BoundaryConditions) -> Inflow:
    """The inflow, after checking that every cap has its condition and coronary periods match it."""
    if bcs.inflow is None:
        raise InputError(f"cap {tree.inlet} (inlet): no inflow; give inflow= (a file), an 'inflow' "
                         "in bc=, or use default_outlets=", option="inflow")
    if INFLOW_NAME in tree.caps and tree.caps[INFLOW_NAME].end != "inlet":
        raise InputError(f"cap {INFLOW_NAME}: an outlet has the name reserved for the inflow; rename the face")
    bcs.check_caps(tree.inlet, tree.outlets)
    period = bcs.inflow.period_s
    for cap, bc in bcs.outlets.items():
        if isinstance(bc, Coronary) and len(bc.t) > 1 and period > 0:
            p = bc.t[-1] - bc.t[0]
            if abs(p - period) > 1e-6 * period:
                raise InputError(f"{bcs.sources[cap]}: cap {cap}: Pim period {p:g} s differs from the "
                                 f"inflow period {period:g} s; give both over the same cycle")
    return bcs.inflow


def _bc_values(bc: RCR | Resistance | Coronary) -> tuple[str, dict]:
    if isinstance(bc, RCR):
        return "RCR", {"Rp": bc.Rp, "C": bc.C, "Rd": bc.Rd, "Pd": bc.Pd}
    if isinstance(bc, Resistance):
        return "RESISTANCE", {"R": bc.R, "Pd": bc.Pd}
    return "CORONARY", {"Ra1": bc.Ra1, "Ra2": bc.Ra2, "Ca": bc.Ca, "Cc": bc.Cc, "Rv1": bc.Rv1,
                        "P_v": bc.P_v, "t": list(bc.t), "Pim": list(bc.Pim)}


def zerod_network(tree: SegmentedTree, bcs: BoundaryConditions, *, blood: Blood = Blood(),
                  material: Material = Material(), cycles: int = 10, steps_per_cycle: int = 1000,
                  model_name: str = "rom2fmu", source: str = "") -> dict:
    """The svZeroDSolver JSON dict of the tree with its boundary conditions.

    Vessels ``branch{B}_seg{s}`` (ids in that order), junctions ``J{k}``: first the real
    junctions (all inlet and outlet vessels), then the 1-to-1 joints between consecutive
    segments. ``_rom2fmu_caps`` maps cap name -> {"vessel", "end", "bc_name", "area_cm2"};
    ``_rom2fmu_probes`` (when the tree has probes) probe name -> {"vessel", "end"}, where
    ``rom2fmu compare`` reads the probe.
    """
    inflow = check_conditions(tree, bcs)
    if cycles < 1 or steps_per_cycle < 2:
        raise InputError(f"cycles={cycles}, steps_per_cycle={steps_per_cycle}: need at least "
                         "1 cycle and 2 points per cycle", option="cycles" if cycles < 1 else "steps_per_cycle")
    segments = tree.segments
    ids = {s.name: k for k, s in enumerate(segments)}
    cap_of_vessel_end = {(tree.cap_segment(c).name, e.end): c for c, e in tree.caps.items()}
    vessels = []
    for s in segments:
        v = {"vessel_id": ids[s.name], "vessel_name": s.name, "vessel_length": s.length_cm,
             "zero_d_element_type": "BloodVessel", "zero_d_element_values": vessel_values(s, blood, material)}
        ends = {}
        if (s.name, "inlet") in cap_of_vessel_end:
            ends["inlet"] = INFLOW_NAME
        if (s.name, "outlet") in cap_of_vessel_end:
            ends["outlet"] = cap_of_vessel_end[(s.name, "outlet")]
        if ends:
            v["boundary_conditions"] = ends
        vessels.append(v)

    junctions = []
    for j in tree.junctions:
        junctions.append({
            "junction_name": f"J{len(junctions)}", "junction_type": "NORMAL_JUNCTION",
            "inlet_vessels": [ids[tree.branches[b].segments[-1].name] for b in j.inlets],
            "outlet_vessels": [ids[tree.branches[b].segments[0].name] for b in j.outlets],
        })
    for b in tree.branches.values():
        for up, down in zip(b.segments[:-1], b.segments[1:]):
            junctions.append({"junction_name": f"J{len(junctions)}", "junction_type": "NORMAL_JUNCTION",
                              "inlet_vessels": [ids[up.name]], "outlet_vessels": [ids[down.name]]})

    conditions = [{"bc_name": INFLOW_NAME, "bc_type": "FLOW",
                   "bc_values": {"t": inflow.t_s.tolist(), "Q": inflow.q_ml_s.tolist()}}]
    for cap in tree.outlets:
        kind, values = _bc_values(bcs.outlets[cap])
        conditions.append({"bc_name": cap, "bc_type": kind, "bc_values": values})

    caps = {c: {"vessel": tree.cap_segment(c).name, "end": e.end,
                "bc_name": INFLOW_NAME if c == tree.inlet else c, "area_cm2": tree.cap_area_cm2(c)}
            for c, e in tree.caps.items()}
    probes = {name: {"vessel": seg.name, "end": end} for name, (seg, end) in tree.probe_names().items()}
    return {
        "_rom2fmu": {"source": source, "segments": tree.mode, "inlet": tree.inlet,
                     "material": {**material.__dict__, "branch_ehr": [list(p) for p in material.branch_ehr]},
                     "notes": list(bcs.notes)},
        "_rom2fmu_caps": caps,
        **({"_rom2fmu_probes": probes} if probes else {}),
        "simulation_parameters": {
            "density": blood.density, "viscosity": blood.viscosity, "model_name": model_name,
            "number_of_cardiac_cycles": int(cycles),
            "number_of_time_pts_per_cardiac_cycle": int(steps_per_cycle),
        },
        "vessels": vessels,
        "junctions": junctions,
        "boundary_conditions": conditions,
    }
