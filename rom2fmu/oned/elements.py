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

# stabilisation blows up with a vanishing viscosity (the reference drops |C| below this)
_SMALL_NU = 1e-4


def _abs2x2(a00, a01, a10, a11):
    """Matrix absolute value |A| = (A^2 + |det A| I) / sqrt(tr A^2 + 2 |det A|) of 2x2
    matrices with real eigenvalues (element-wise arrays); zero where A vanishes."""
    b00 = a00 * a00 + a01 * a10
    b01 = a00 * a01 + a01 * a11
    b10 = a10 * a00 + a11 * a10
    b11 = a10 * a01 + a11 * a11
    det = np.abs(a00 * a11 - a01 * a10)
    scale = np.sqrt(np.maximum(b00 + b11 + 2.0 * det, 0.0))
    inv = np.where(scale > 1e-8, 1.0 / np.where(scale > 1e-8, scale, 1.0), 0.0)
    return (b00 + det) * inv, b01 * inv, b10 * inv, (b11 + det) * inv


def element_residual(mesh: Mesh, ue: np.ndarray, une: np.ndarray, friction_el: np.ndarray,
                     dt: float, stabilize: bool) -> np.ndarray:
    """Residuals (n_el, 4) ordered [mass_a, momentum_a, mass_b, momentum_b].

    ``ue``/``une``: current / previous element unknowns (n_el, 4) = S_a, Q_a, S_b, Q_b;
    ``friction_el``: friction coefficient N per element (cm^2/s).
    """
    fl, seg = mesh.fluid, mesh.el_seg
    rho, nu, delta = fl.rho[seg][:, None], fl.nu[seg][:, None], fl.delta[seg][:, None]
    n_fr = friction_el[:, None]
    h = mesh.el_h[:, None]
    na, nb = mesh.qp_shape
    s = ue[:, 0:1] * na + ue[:, 2:3] * nb
    q = ue[:, 1:2] * na + ue[:, 3:4] * nb
    ds = (ue[:, 2:3] - ue[:, 0:1]) / h
    dq = (ue[:, 3:4] - ue[:, 1:2]) / h
    s_old = une[:, 0:1] * na + une[:, 2:3] * nb
    q_old = une[:, 1:2] * na + une[:, 3:4] * nb
    wall = mesh.wall_qp
    jw = h / 2.0 * mesh.qp_weight

    u = q / s
    f_mom = (1.0 + delta) * q * u + wall.pressure_integral(s) / rho
    g_mom = n_fr * u + wall.taper_source(s) / rho
    visc = nu * dq
    ds_t, dq_t = s - s_old, q - q_old
    out = np.empty((ue.shape[0], 4))
    dn = (-1.0 / h, 1.0 / h)
    shapes = (na, nb)

    if stabilize:
        dpds, dpdz = wall.dp_ds(s), wall.dp_dz(s)
        a21 = -(1.0 + delta) * u * u + s / rho * dpds
        a22 = 2.0 * (1.0 + delta) * u
        c21 = -dpdz / rho
        c22 = n_fr / s
        g2 = n_fr * u - s / rho * dpdz
        zero = np.zeros_like(a21)
        m00, m01, m10, m11 = _abs2x2(zero, zero + 1.0, a21, a22)
        if np.all(fl.nu >= _SMALL_NU):
            k00, k01, k10, k11 = _abs2x2(zero, zero, c21, c22)
        else:
            small = (nu < _SMALL_NU)
            k00, k01, k10, k11 = (np.where(small, 0.0, x) for x in _abs2x2(zero, zero, c21, c22))
        t00 = 2.0 / dt + 2.0 / h * m00 + k00
        t01 = 2.0 / h * m01 + k01
        t10 = 2.0 / h * m10 + k10
        t11 = 2.0 / dt + 2.0 / h * m11 + 12.0 / (h * h) * nu + k11
        det = t00 * t11 - t01 * t10
        tau00, tau01, tau10, tau11 = t11 / det, -t01 / det, -t10 / det, t00 / det
        # strong residual of the steady operator (the reference leaves the time term out)
        res1 = dq
        res2 = a21 * ds + a22 * dq - g2

    for a in (0, 1):
        n_a, dn_a = shapes[a], dn[a]
        r1 = dt * dn_a * q - n_a * ds_t
        r2 = dt * (dn_a * f_mom - dn_a * visc + n_a * g_mom) - n_a * dq_t
        if stabilize:
            # (A^T-like test operator of node a) . tau . strong residual
            b10 = dn_a * a21 - n_a * c21
            b11 = dn_a * a22 - n_a * c22
            c0 = dn_a * tau10           # row 0 of (aux_a . tau); aux_a row 0 = [0, dn_a]
            c1 = dn_a * tau11
            d0 = b10 * tau00 + b11 * tau10
            d1 = b10 * tau01 + b11 * tau11
            r1 = r1 + dt * (c0 * res1 + c1 * res2)
            r2 = r2 + dt * (d0 * res1 + d1 * res2)
        out[:, 2 * a] = np.sum(jw * r1, axis=1)
        out[:, 2 * a + 1] = np.sum(jw * r2, axis=1)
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
