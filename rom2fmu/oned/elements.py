"""The vessel equations on every linear element at once (conservative form).

Unknowns U = (S, Q). Mass and momentum, with F the flux and G the source:

    dS/dt + dQ/dz = 0
    dQ/dt + d/dz[(1 + delta) Q^2/S + I(S)/rho] - nu d2Q/dz2 = N Q/S + J(S)/rho

(I, J: pressure integral and taper source of :mod:`rom2fmu.oned.material`; N: friction).
Galerkin with linear shape functions, optional Galerkin/least-squares stabilisation (tau
from |A| and |C| of the quasi-linear form, as in the reference solver). In time the caller
gives dU/dt ~ (U - U*)/dt: backward Euler (U* = U_n) or BDF2 (U* = (4 U_n - U_n-1)/3 with
2/3 of the step). The element residual of node a, multiplied by -dt like the reference's, is

    r_a = sum_qp jw [dt (N_a' F - N_a' nu Q' + N_a G) - N_a (U - U*)] + r_GLS,a

and the boundary fluxes of the segment ends are added by :mod:`rom2fmu.oned.boundaries`.
"""
from __future__ import annotations

import numpy as np

from rom2fmu.oned.mesh import Mesh

def element_residual(mesh: Mesh, ue: tuple, old_qp: tuple, friction_el: np.ndarray,
                     dt: float, stabilize: bool) -> tuple:
    """Residuals (mass_a, momentum_a, mass_b, momentum_b), each (n_el,).

    ``ue``: element unknowns (S_a, Q_a, S_b, Q_b), each (n_el,); ``old_qp``: the previous
    state (S, Q) at the Gauss points (:func:`at_gauss_points`); ``friction_el``: friction
    coefficient N per element (cm^2/s). Quadrature-point arrays are (n_qp, n_el) so that
    every operation runs over contiguous memory.
    """
    fl = mesh.fluid
    nu, c_mom, inv_rho = fl.nu_el, fl.c_mom_el, fl.inv_rho_el
    n_fr = friction_el
    h, inv_h = mesh.el_h, mesh.el_inv_h
    na, nb = mesh.qp_shape[0][:, None], mesh.qp_shape[1][:, None]   # (n_qp, 1)
    w, wn = mesh.qp_weight, mesh.qp_wn       # quadrature sums are (n_qp,) @ (n_qp, n_el)
    sa, qa, sb, qb = ue
    s = na * sa + nb * sb
    q = na * qa + nb * qb
    ds = (sb - sa) * inv_h
    dq = (qb - qa) * inv_h
    ds_t = s - old_qp[0]
    dq_t = q - old_qp[1]
    integral, source, dpds, dpdz = mesh.wall_qp.momentum_terms(s, stabilize)

    u = q / s
    f_mom = c_mom * q * u + integral * inv_rho - nu * dq
    g_t = dt * (n_fr * u + source * inv_rho) - dq_t
    half_h = 0.5 * h
    # mass: dt dN_a int(Q) - int(N_a dS);  momentum: dt dN_a int(F - nu Q') + int(N_a (dt G - dQ))
    flux1 = 0.5 * dt * (w @ q)
    flux2 = 0.5 * dt * (w @ f_mom)
    m_a, m_b = half_h * (wn @ ds_t)
    g_a, g_b = half_h * (wn @ g_t)
    r1a, r1b = -flux1 - m_a, flux1 - m_b
    r2a, r2b = -flux2 + g_a, flux2 + g_b

    if stabilize:
        a21 = -c_mom * u * u + s * inv_rho * dpds
        a22 = 2.0 * c_mom * u
        c21 = -dpdz * inv_rho
        c22 = n_fr / s
        # |A| for A = [[0, 1], [a21, a22]] (real eigenvalues: subcritical flow)
        det = np.abs(a21)
        inv_scale = 1.0 / np.sqrt(2.0 * a21 + a22 * a22 + 2.0 * det)
        two_h = 2.0 * inv_h
        # |C| for C = [[0, 0], [c21, c22]] is [[0, 0], [c21 sign(c22), |c22|]]; the reference
        # drops it where the viscosity is negligible
        k10, k11 = c21 * np.sign(c22), np.abs(c22)
        if fl.small_nu_el is not None:
            k10, k11 = np.where(fl.small_nu_el, 0.0, k10), np.where(fl.small_nu_el, 0.0, k11)
        t00 = 2.0 / dt + two_h * (a21 + det) * inv_scale
        t01 = two_h * a22 * inv_scale
        t10 = two_h * a22 * a21 * inv_scale + k10
        t11 = 2.0 / dt + two_h * (a21 + a22 * a22 + det) * inv_scale + fl.visc_tau_el + k11
        inv_det = 1.0 / (t00 * t11 - t01 * t10)
        res2 = a21 * ds + a22 * dq - (n_fr * u - s * inv_rho * dpdz)
        x = (t11 * dq - t01 * res2) * inv_det     # tau . strong residual (res1 = dQ/dz)
        y = (t00 * res2 - t10 * dq) * inv_det
        gy = 0.5 * dt * (w @ y)
        gm = 0.5 * dt * (w @ (a21 * x + a22 * y))
        cxy = c21 * x + c22 * y
        ca, cb = dt * half_h * (wn @ cxy)
        r1a, r1b = r1a - gy, r1b + gy
        r2a, r2b = r2a - gm - ca, r2b + gm - cb
    return r1a, r2a, r1b, r2b


def at_gauss_points(mesh: Mesh, ue: tuple) -> tuple:
    """(S, Q) at the Gauss points, (n_qp, n_el) each, of element unknowns ``ue``."""
    na, nb = mesh.qp_shape[0][:, None], mesh.qp_shape[1][:, None]
    return na * ue[0] + nb * ue[2], na * ue[1] + nb * ue[3]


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
