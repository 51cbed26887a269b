"""Element data of the vessel equations and the stenosis friction.

The element equations themselves (Galerkin, optional GLS, the residual and its Jacobian)
are compiled loops in :mod:`rom2fmu.oned.kernels`; :func:`element_arrays` packs the mesh
constants they read, :func:`stenosis_friction` gives the friction coefficient N of
stenosis segments from the current state (Newton holds it fixed within an iteration).
"""
from __future__ import annotations

import numpy as np

from rom2fmu.oned.mesh import Mesh
from rom2fmu.physics import KT_STENOSIS


def element_arrays(mesh: Mesh) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The constants the kernels read, packed per element for contiguous access:
    ``el`` (n_el, 7): h, 1/h, nu, 1 + delta, 1/rho, 12 nu/h^2, small-nu flag;
    ``wq`` (n_el, n_qp, 8): the wall at the Gauss points (:meth:`Wall.packed`);
    ``qp`` (3, n_qp): N_a, N_b and the weights."""
    fl = mesh.fluid
    small = fl.small_nu_el if fl.small_nu_el is not None else np.zeros(mesh.el_h.size, bool)
    el = np.stack([mesh.el_h, mesh.el_inv_h, fl.nu_el, fl.c_mom_el, fl.inv_rho_el, fl.visc_tau_el, small.astype(float)], axis=1)
    wq = np.ascontiguousarray(mesh.wall_qp.packed().transpose(1, 0, 2))   # (n_el, n_qp, 8)
    qp = np.ascontiguousarray(np.vstack([mesh.qp_shape, mesh.qp_weight[None, :]]), dtype=float)
    return np.ascontiguousarray(el), wq, qp


def stenosis_friction(mesh: Mesh, u: np.ndarray, seg: np.ndarray, upstream: np.ndarray,
                      kt: float = KT_STENOSIS, smooth_q: float = 1e-3) -> np.ndarray:
    """Friction N [cm^2/s] of stenosis segments ``seg`` with upstream segments ``upstream``.

    Young-Tsai loss as written for svOneDSolver (Wan et al. 2002): the pressure drop
    dP = rho/2 (Q/S1)^2 [2 (Kv/Re0 + Kt/2 (S0/S1 - 1)^2) (S1/S0)^2] with Kv = 32 La/D0 (S0/S1)^2,
    La = 0.83 L + 1.64 D1, spread over the segment as N Q/S1. S0 is the upstream outlet area,
    S1 and Q the stenosis inlet area and flow (areas of the section the fluid sees, so the
    reference ones for SMALL_DISPLACEMENT walls). Unlike the reference, the loss is kept in
    backflow (|Q| smoothed by ``smooth_q`` mL/s, so dP = -dP(-Q)) and never falls below the
    Poiseuille friction (smooth maximum).
    """
    fl = mesh.fluid
    ends = np.concatenate([mesh.last_node[upstream], mesh.first_node[seg]])
    s0, s1 = np.split(mesh.wall_node.take(ends).section(u[2 * ends]), 2)
    q1 = u[2 * mesh.first_node[seg] + 1]
    length = mesh.law.length_cm[seg]
    a = s1 / s0
    d0 = np.sqrt(4.0 * s0 / np.pi)
    d1 = np.sqrt(4.0 * s1 / np.pi)
    la = 0.83 * length + 1.64 * d1
    kv = 32.0 * la / d0 / (a * a)
    nu0 = fl.nu[upstream]
    # N = -(Kv nu S0 a^2/(D0 L) + Kt/2 (1-a)^2 |Q|/L): viscous part linear, inertial part quadratic in Q
    loss = kv * nu0 * s0 * a * a / (d0 * length) + 0.5 * kt * (1.0 - a) ** 2 * np.sqrt(q1 * q1 + smooth_q ** 2) / length
    pois = -fl.friction[seg]
    gap = loss - pois
    return -(pois + 0.5 * (gap + np.sqrt(gap * gap + (1e-6 * pois) ** 2)))
