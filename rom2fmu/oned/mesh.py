"""Finite-element mesh and unknown numbering of a :class:`OneDModel`.

Every segment gets ``n_elements`` equal linear elements and its own nodes (a joint ties the
end nodes of its segments by constraint rows). Unknowns: area S and flow Q at every node,
interleaved (``2 g`` is S of global node ``g``, ``2 g + 1`` its Q), then the joint
multipliers. Everything the assembly needs is an index array built once here.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rom2fmu.oned.material import SegmentLaw, Wall, wall_at
from rom2fmu.oned.model import OneDModel


@dataclass(frozen=True)
class Fluid:
    """Blood properties per segment: density [g/cm^3], kinematic viscosity [cm^2/s],
    momentum-correction excess delta = 1/(1+zeta) (or the material's flux coefficient - 1),
    Poiseuille-type friction N = -2 pi nu (zeta+2)."""

    rho: np.ndarray
    mu: np.ndarray
    nu: np.ndarray
    delta: np.ndarray
    friction: np.ndarray
    rho_el: np.ndarray = None          # the same, per element
    nu_el: np.ndarray = None
    delta_el: np.ndarray = None
    small_nu_el: np.ndarray | None = None  # elements where the stabilisation ignores friction
    c_mom_el: np.ndarray = None        # 1 + delta, 1/rho, 12 nu/h^2 per element
    inv_rho_el: np.ndarray = None
    visc_tau_el: np.ndarray = None

# the stabilisation blows up with a vanishing viscosity; below this the reference drops |C|
SMALL_NU = 1e-4


@dataclass(frozen=True)
class Mesh:
    """Index arrays and wall data of the discretised network (see module docstring)."""

    n_nodes: int
    n_dof: int
    first_node: np.ndarray       # per segment, global index of its inlet node
    last_node: np.ndarray        # per segment, global index of its outlet node
    node_seg: np.ndarray         # per node, its segment
    node_z: np.ndarray           # per node, cm from its segment inlet
    el_seg: np.ndarray           # per element, its segment
    el_node: np.ndarray          # per element, global index of its first node
    el_h: np.ndarray             # per element, length [cm]
    el_inv_h: np.ndarray         # 1/el_h
    el_dofs: np.ndarray          # (n_el, 4): S_a, Q_a, S_b, Q_b
    qp_shape: np.ndarray         # (2, n_qp): shape functions N_a at the Gauss points
    qp_weight: np.ndarray        # (n_qp,)
    qp_wn: np.ndarray            # (2, n_qp): weight times N_a
    wall_qp: Wall                # (n_qp, n_el)
    wall_node: Wall              # (n_nodes,)
    law: SegmentLaw
    fluid: Fluid


def build_mesh(model: OneDModel, n_multipliers: int) -> Mesh:
    """Mesh of ``model`` with ``n_multipliers`` extra unknowns appended after the nodal ones."""
    segs = model.segments
    mats = [model.materials[s.material] for s in segs]
    n_el_seg = np.array([s.n_elements for s in segs])
    length = np.array([s.length_cm for s in segs], float)
    first = np.concatenate([[0], np.cumsum(n_el_seg + 1)[:-1]])
    last = first + n_el_seg
    n_nodes = int(last[-1] + 1)
    node_seg = np.repeat(np.arange(len(segs)), n_el_seg + 1)
    local = np.arange(n_nodes) - first[node_seg]
    h_seg = length / n_el_seg
    node_z = local * h_seg[node_seg]
    el_seg = np.repeat(np.arange(len(segs)), n_el_seg)
    el_node = np.arange(len(el_seg)) + el_seg  # each segment adds one node more than elements
    el_h = h_seg[el_seg]
    el_dofs = np.stack([2 * el_node, 2 * el_node + 1, 2 * el_node + 2, 2 * el_node + 3], axis=1)

    xi, w = np.polynomial.legendre.leggauss(model.options.quad_points)
    shape = np.stack([(1.0 - xi) / 2.0, (1.0 + xi) / 2.0])
    z_a = node_z[el_node]
    z_qp = z_a[:, None] + (xi[None, :] + 1.0) / 2.0 * el_h[:, None]

    law = SegmentLaw.from_materials(mats, [s.area_in_cm2 for s in segs], [s.area_out_cm2 for s in segs], length)
    z_qp = np.ascontiguousarray(z_qp.T)
    seg_qp = np.ascontiguousarray(np.broadcast_to(el_seg[None, :], z_qp.shape))
    rho = np.array([m.density_g_cm3 for m in mats])
    mu = np.array([m.viscosity_poise for m in mats])
    zeta = np.array([m.zeta for m in mats])
    nu = mu / rho
    delta = np.array([1.0 / (1.0 + m.zeta) if m.flux_coefficient is None else m.flux_coefficient - 1.0
                      for m in mats])
    small = nu[el_seg] < SMALL_NU
    fluid = Fluid(rho=rho, mu=mu, nu=nu, delta=delta, friction=-2.0 * np.pi * nu * (zeta + 2.0),
                  rho_el=rho[el_seg], nu_el=nu[el_seg], delta_el=delta[el_seg],
                  small_nu_el=small if small.any() else None, c_mom_el=1.0 + delta[el_seg],
                  inv_rho_el=1.0 / rho[el_seg], visc_tau_el=12.0 * nu[el_seg] / el_h ** 2)
    return Mesh(n_nodes=n_nodes, n_dof=2 * n_nodes + n_multipliers, first_node=first, last_node=last,
                node_seg=node_seg, node_z=node_z, el_seg=el_seg, el_node=el_node, el_h=el_h, el_inv_h=1.0 / el_h,
                el_dofs=el_dofs, qp_shape=shape, qp_weight=w, qp_wn=shape * w, wall_qp=wall_at(law, seg_qp, z_qp),
                wall_node=wall_at(law, node_seg, node_z), law=law, fluid=fluid)


def initial_state(model: OneDModel, mesh: Mesh, pressure_barye: float | None = None) -> np.ndarray:
    """Reference areas (linear in area between the segment ends, as svOneDSolver starts) or,
    given ``pressure_barye``, the areas at that pressure; no flow except the first
    segment's inlet Q0, zero multipliers."""
    u = np.zeros(mesh.n_dof)
    seg = mesh.node_seg
    if pressure_barye is None:
        a_in = np.array([s.area_in_cm2 for s in model.segments])[seg]
        a_out = np.array([s.area_out_cm2 for s in model.segments])[seg]
        frac = mesh.node_z / mesh.law.length_cm[seg]
        u[0:2 * mesh.n_nodes:2] = a_in + frac * (a_out - a_in)
    else:
        u[0:2 * mesh.n_nodes:2] = mesh.wall_node.area(np.full(mesh.n_nodes, float(pressure_barye)))
    u[2 * mesh.first_node[0] + 1] = model.segments[0].q0_ml_s
    return u
