"""Build the 1D model of a segmented tree: an svOneDSolver deck as data (``rom2fmu.oned.OneDModel``).

One SEGMENT per segment of the tree (linear area taper between its end areas), a JOINT at
every junction and between consecutive segments of a branch, a FLOW inlet table ``INFLOW``
and one outlet table ``<cap>_BC`` per outlet. ``rom2fmu.oned.write_deck`` writes the model as
deck text; ``rom2fmu.oned.solve`` solves it without any text in between.
"""
from __future__ import annotations

import math
import re

import numpy as np

from rom2fmu.geometry.segments import Segment as TreeSegment
from rom2fmu.geometry.segments import SegmentedTree
from rom2fmu.network.build.builders import INFLOW_NAME, Blood, Material, check_conditions, check_positive
from rom2fmu.network.build.conditions import RCR, BoundaryConditions, OutletBC, Resistance
from rom2fmu.oned.model import DataTable, Joint, Node, OneDModel, Segment, SolverOptions
from rom2fmu.oned.model import Material as OneDMaterial

#: the velocity-profile exponent of the deck's material (svOneDSolver's usual 2: Poiseuille)
ZETA = 2.0
#: Newton tolerance of the deck's SOLVEROPTIONS (svOneDSolver's examples use 1e-8)
NEWTON_TOL = 1.0e-8


def element_count(seg: TreeSegment, elements_per_cm: float, min_elements: int) -> int:
    """Finite elements of a 1D segment: ``max(min_elements, ceil(length * elements_per_cm))``."""
    return max(int(min_elements), int(math.ceil(seg.length_cm * elements_per_cm - 1e-9)))


def deck_token(name: str) -> str:
    """A deck-safe name (the deck splits on spaces and commas)."""
    return re.sub(r"[^A-Za-z0-9_.-]", "_", name)


def _outlet_table(cap: str, bc: OutletBC) -> tuple[str, DataTable]:
    """The outlet kind and its parameter table, in the deck format's order."""
    name = f"{deck_token(cap)}_BC"
    if isinstance(bc, RCR):
        return "RCR", DataTable(name, (0.0,) * 4, (bc.Rp, bc.C, bc.Rd, bc.Pd))
    if isinstance(bc, Resistance):
        return "RESISTANCE", DataTable(name, (0.0,) * 2, (bc.R, bc.Pd))
    head = (bc.Ra1, bc.Ra2, bc.Ca, bc.Cc, bc.Rv1, bc.P_v)
    return "CORONARY", DataTable(name, (-1.0,) * 6 + tuple(map(float, bc.t)), head + tuple(map(float, bc.Pim)))


def _materials(blood: Blood, material: Material, pressure_ref: float, zeta: float) -> dict[int | None, OneDMaterial]:
    """The deck's materials: ``MAT1`` (key None) and ``MAT_B<b>`` for each branch of
    ``material.branch_ehr``; LINEAR's (and SMALL_DISPLACEMENT's) k1 is 4/3 Eh/r, which gives
    the 0D model's compliance."""
    if material.kind == "olufsen":
        return {None: OneDMaterial("MAT1", "OLUFSEN", blood.density, blood.viscosity, pressure_ref, zeta,
                                   material.k1, material.k2, material.k3)}
    out = {None: OneDMaterial("MAT1", material.kind.upper(), blood.density, blood.viscosity, pressure_ref, zeta,
                              4.0 / 3.0 * material.ehr)}
    for branch, ehr in material.branch_ehr:
        out[int(branch)] = OneDMaterial(f"MAT_B{int(branch)}", material.kind.upper(), blood.density,
                                        blood.viscosity, pressure_ref, zeta, 4.0 / 3.0 * ehr)
    return out


def oned_model(tree: SegmentedTree, bcs: BoundaryConditions, *, blood: Blood = Blood(),
               material: Material = Material(), elements_per_cm: float = 10.0, min_elements: int = 5,
               dt_s: float = 1e-3, cycles: int = 5, save_interval: int = 10, pressure_ref: float = 0.0,
               zeta: float = ZETA, model_name: str = "rom2fmu", source: str = "") -> OneDModel:
    """The 1D model of the tree with its boundary conditions (CGS).

    ``elements_per_cm`` elements per cm and at least ``min_elements`` per segment (the paper
    uses about 100 per cm). The stenosis segment of an automatically cut branch gets loss type
    STENOSIS with its proximal segment upstream. The time step is ``dt_s`` adjusted to divide
    the inflow period; ``cycles`` periods are run. The material's reference pressure is
    ``pressure_ref`` [dyn/cm^2], its velocity-profile exponent ``zeta`` (momentum correction
    1 + 1/(1 + zeta), friction 2 pi nu (zeta + 2)). ``comments`` record where each cap is (``cap <name>: <end> of
    <segment>``); outlet tables are named ``<cap>_BC``.
    """
    for keyword, value in (("elements_per_cm", elements_per_cm), ("dt_s", dt_s), ("min_elements", min_elements),
                           ("cycles", cycles), ("save_interval", save_interval), ("velocity_profile", zeta)):
        check_positive(keyword, value)
    inflow = check_conditions(tree, bcs)
    period = inflow.period_s if inflow.period_s > 0 else 1.0
    steps_per_cycle = max(1, round(period / dt_s))
    segments = tree.segments
    ids = {s.name: k for k, s in enumerate(segments)}
    # node k at the upstream end of segment k (shared at joints); extra nodes at outlet ends
    node_of_start: dict[str, int] = {}
    node_xyz: list[np.ndarray] = []
    for s in segments:
        node_of_start[s.name] = len(node_xyz)
        node_xyz.append(tree.branches[s.branch].point_at(s.start_cm))
    node_of_end: dict[str, int] = {}
    joints: list[Joint] = []

    def joint(node: int, ins: list[int], outs: list[int]) -> None:
        joints.append(Joint(f"J{len(joints)}", str(node), tuple(ins), tuple(outs)))

    for j in tree.junctions:
        node = node_of_start[tree.branches[j.outlets[0]].segments[0].name]
        for b in j.outlets:
            node_of_start[tree.branches[b].segments[0].name] = node
        for b in j.inlets:
            node_of_end[tree.branches[b].segments[-1].name] = node
        joint(node, [ids[tree.branches[b].segments[-1].name] for b in j.inlets],
              [ids[tree.branches[b].segments[0].name] for b in j.outlets])
    for b in tree.branches.values():
        for up, down in zip(b.segments[:-1], b.segments[1:]):
            node_of_end[up.name] = node_of_start[down.name]
            joint(node_of_start[down.name], [ids[up.name]], [ids[down.name]])
    for s in segments:
        if s.name not in node_of_end:
            node_of_end[s.name] = len(node_xyz)
            node_xyz.append(tree.branches[s.branch].point_at(s.end_cm))
    used = sorted(set(node_of_start.values()) | set(node_of_end.values()))

    materials = _materials(blood, material, pressure_ref, zeta)
    outlet_of = {tree.cap_segment(c).name: c for c in tree.outlets}
    tables: dict[str, DataTable] = {}
    out_segments: list[Segment] = []
    for s in segments:
        loss, upstream = "NONE", 0
        if s.stenosis and s.index > 0:
            loss, upstream = "STENOSIS", ids[tree.branches[s.branch].segments[s.index - 1].name]
        kind, table = "NOBOUND", "NONE"
        if s.name in outlet_of:
            kind, data = _outlet_table(outlet_of[s.name], bcs.outlets[outlet_of[s.name]])
            tables[data.name], table = data, data.name
        out_segments.append(Segment(
            s.name, ids[s.name], s.length_cm, element_count(s, elements_per_cm, min_elements),
            str(node_of_start[s.name]), str(node_of_end[s.name]), s.area_in_cm2, s.area_out_cm2, 0.0,
            materials.get(s.branch, materials[None]).name,
            loss=loss, upstream_segment=upstream, outlet=kind, outlet_table=table))
    tables[INFLOW_NAME] = DataTable(INFLOW_NAME, tuple(map(float, inflow.t_s)), tuple(map(float, inflow.q_ml_s)))
    comments = [f"svOneDSolver deck written by rom2fmu from {source or 'a segmented centerline'} "
                f"(CGS units; segments: {tree.mode})"]
    comments += [f"cap {c}: {e.end} of {tree.cap_segment(c).name}" for c, e in tree.caps.items()]
    return OneDModel(
        name=f"{deck_token(model_name)}_",
        nodes=[Node(str(n), *map(float, node_xyz[n])) for n in used],
        joints=joints,
        segments=out_segments,
        tables=tables,
        materials={m.name: m for m in materials.values()},
        options=SolverOptions(period / steps_per_cycle, int(save_interval), int(cycles * steps_per_cycle), 2,
                              INFLOW_NAME, "FLOW", NEWTON_TOL),
        source=source or "<segmented tree>",
        comments=tuple(comments),
    )
