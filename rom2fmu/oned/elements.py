"""The vessel equations on every linear element at once (conservative form).

Unknowns U = (S, Q). Mass and momentum, with F the flux and G the source:

    dS/dt + dQ/dz = 0
    dQ/dt + d/dz[(1 + delta) Q^2/S + I(S)/rho] - nu d2Q/dz2 = N Q/S + J(S)/rho

(I, J: pressure integral and taper source of :mod:`rom2fmu.oned.material`; N: friction).
Galerkin with linear shape functions, backward Euler in time, optional
Galerkin/least-squares stabilisation (tau from |A| and |C| of the quasi-linear form, as in
the reference solver). The element residual of node a, multiplied by -dt like the
reference's, is

    r_a = sum_qp jw [dt (N_a' F - N_a' nu Q' + N_a G) - N_a (U - U_n)] + r_GLS,a

and the boundary fluxes of the segment ends are added by :mod:`rom2fmu.oned.boundaries`.
"""
from __future__ import annotations

import numpy as np

from rom2fmu.oned.mesh import Mesh

def element_residual(mesh: Mesh, ue: np.ndarray, une: np.ndarray, friction_el: np.ndarray,
                     dt: float, stabilize: bool) -> np.ndarray:
    """Residuals (n_el, 4) ordered [mass_a, momentum_a, mass_b, momentum_b].

    ``ue``/``une``: current / previous element unknowns (n_el, 4) = S_a, Q_a, S_b, Q_b;
    ``friction_el``: friction coefficient N per element (cm^2/s). Quadrature sums are
    matrix products with the weights (w) and weighted shape functions (w N_a).
    """
    fl, seg = mesh.fluid, mesh.el_seg
    rho, nu, delta = fl.rho_el[:, None], fl.nu_el[:, None], fl.delta_el[:, None]
    n_fr = friction_el[:, None]
    h = mesh.el_h[:, None]
    shape = mesh.qp_shape                    # (2, n_qp)
    w = mesh.qp_weight                       # (n_qp,)
    wn = (shape * w).T                       # (n_qp, 2): w N_a
    half_h = 0.5 * mesh.el_h[:, None]
    s = ue[:, 0::2] @ shape
    q = ue[:, 1::2] @ shape
    ds = (ue[:, 2:3] - ue[:, 0:1]) / h
    dq = (ue[:, 3:4] - ue[:, 1:2]) / h
    ds_t = s - une[:, 0::2] @ shape
    dq_t = q - une[:, 1::2] @ shape
    integral, source, dpds, dpdz = mesh.wall_qp.momentum_terms(s, stabilize)

    u = q / s
    c_mom = 1.0 + delta
    f_mom = c_mom * q * u + integral / rho - nu * dq
    g_mom = n_fr * u + source / rho
    sign = np.array([-1.0, 1.0])             # h dN_a/dz
    # mass: dt dN_a int(Q) - int(N_a dS);  momentum: dt dN_a int(F - nu Q') + int(N_a (dt G - dQ))
    flux1 = (dt * (q @ w))[:, None] * 0.5 * sign
    flux2 = (dt * (f_mom @ w))[:, None] * 0.5 * sign
    r1 = flux1 - half_h * (ds_t @ wn)
    r2 = flux2 + half_h * ((dt * g_mom - dq_t) @ wn)

    if stabilize:
        a21 = -c_mom * u * u + s / rho * dpds
        a22 = 2.0 * c_mom * u
        c21 = -dpdz / rho
        c22 = n_fr / s
        # |A| for A = [[0, 1], [a21, a22]] (real eigenvalues: subcritical flow)
        det = np.abs(a21)
        scale = np.sqrt(2.0 * a21 + a22 * a22 + 2.0 * det)
        m00, m01, m10, m11 = (a21 + det) / scale, a22 / scale, a22 * a21 / scale, (a21 + a22 * a22 + det) / scale
        # |C| for C = [[0, 0], [c21, c22]]: [[0, 0], [c21 sign(c22), |c22|]] (zero where the
        # viscosity is negligible, as the reference)
        k11 = np.abs(c22)
        k10 = c21 * np.sign(c22)
        if mesh.fluid.small_nu_el is not None:
            k11 = np.where(mesh.fluid.small_nu_el[:, None], 0.0, k11)
            k10 = np.where(mesh.fluid.small_nu_el[:, None], 0.0, k10)
        t00 = 2.0 / dt + 2.0 / h * m00
        t01 = 2.0 / h * m01
        t10 = 2.0 / h * m10 + k10
        t11 = 2.0 / dt + 2.0 / h * m11 + 12.0 / (h * h) * nu + k11
        inv_det = 1.0 / (t00 * t11 - t01 * t10)
        res1 = dq
        res2 = a21 * ds + a22 * dq - (n_fr * u - s / rho * dpdz)
        x = (t11 * res1 - t01 * res2) * inv_det     # tau . strong residual
        y = (t00 * res2 - t10 * res1) * inv_det
        gy = (dt * (y @ w))[:, None] * 0.5 * sign
        gm = (dt * ((a21 * x + a22 * y) @ w))[:, None] * 0.5 * sign
        r1 = r1 + gy
        r2 = r2 + gm - dt * half_h * ((c21 * x + c22 * y) @ wn)
    out = np.empty((ue.shape[0], 4))
    out[:, 0::2] = r1
    out[:, 1::2] = r2
    return out


def stenosis_friction(mesh: Mesh, u: np.ndarray, seg: np.ndarray, upstream: np.ndarray,
                      kt: float = 1.52, smooth_q: float = 1e-3) -> np.ndarray:
    """Friction N [cm^2/s] of stenosis segments ``seg`` with upstream segments ``upstream``.

    Young-Tsai loss as written for svOneDSolver (Wan et al. 2002): the pressure drop
    dP = rho/2 (Q/S1)^2 [2 (Kv/Re0 + Kt/2 (S0/S1 - 1)^2) (S1/S0)^2] with Kv = 32 La/D0 (S0/S1)^2,
    La = 0.83 L + 1.64 D1, spread over the segment as N Q/S1. S0 is the upstream outlet area,
    S1 and Q the stenosis inlet area and flow. Unlike the reference, the loss is kept in
    backflow (|Q| smoothed by ``smooth_q`` mL/s, so dP = -dP(-Q)) and never falls below the
    Poiseuille friction (smooth maximum).
    """
    fl = mesh.fluid
    s0 = u[2 * mesh.last_node[upstream]]
    s1 = u[2 * mesh.first_node[seg]]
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
