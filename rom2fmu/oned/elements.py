"""The vessel equations on every linear element (conservative form), compiled with numba.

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

Why compiled: a time step of a small network (150 elements) is a few microseconds of
arithmetic, while the same work as numpy array expressions costs ~70 calls of a few
microseconds each per residual; one loop over the elements (numba, cached on disk) removes
that overhead and, on large networks, the temporaries of every expression.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from rom2fmu.oned.material import law_momentum_terms
from rom2fmu.oned.mesh import Mesh

_FD_STEP = 1e-7         # relative finite-difference step of the element Jacobian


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


@njit(cache=True, error_model="numpy", inline="always")
def _element(sa, qa, sb, qb, osa, oqa, osb, oqb, el, wq, qp, n_fr, dt, stabilize):
    """Residuals (mass_a, momentum_a, mass_b, momentum_b) of one element; ``o*``: U* at its nodes."""
    h, inv_h, nu, c_mom, inv_rho, visc_tau, small_nu = el[0], el[1], el[2], el[3], el[4], el[5], el[6]
    half_h = 0.5 * h
    ds = (sb - sa) * inv_h
    dq = (qb - qa) * inv_h
    flux1 = flux2 = m_a = m_b = g_a = g_b = 0.0
    gy = gm = c_a = c_b = 0.0
    for g in range(qp.shape[1]):
        na, nb, w = qp[0, g], qp[1, g], qp[2, g]
        s = na * sa + nb * sb
        q = na * qa + nb * qb
        ds_t = s - (na * osa + nb * osb)
        dq_t = q - (na * oqa + nb * oqb)
        integral, source, dpds, dpdz = law_momentum_terms(s, wq[g])
        u = q / s
        f_mom = c_mom * q * u + integral * inv_rho - nu * dq
        g_t = dt * (n_fr * u + source * inv_rho) - dq_t
        flux1 += w * q
        flux2 += w * f_mom
        m_a += w * na * ds_t
        m_b += w * nb * ds_t
        g_a += w * na * g_t
        g_b += w * nb * g_t
        if stabilize:
            a21 = -c_mom * u * u + s * inv_rho * dpds
            a22 = 2.0 * c_mom * u
            c21 = -dpdz * inv_rho
            c22 = n_fr / s
            # |A| for A = [[0, 1], [a21, a22]] (real eigenvalues: subcritical flow)
            det = abs(a21)
            inv_scale = 1.0 / math.sqrt(2.0 * a21 + a22 * a22 + 2.0 * det)
            two_h = 2.0 * inv_h
            # |C| for C = [[0, 0], [c21, c22]] is [[0, 0], [c21 sign(c22), |c22|]]; the
            # reference drops it where the viscosity is negligible
            if small_nu != 0.0:
                k10 = k11 = 0.0
            else:
                k10 = c21 * ((c22 > 0.0) - (c22 < 0.0))
                k11 = abs(c22)
            t00 = 2.0 / dt + two_h * (a21 + det) * inv_scale
            t01 = two_h * a22 * inv_scale
            t10 = two_h * a22 * a21 * inv_scale + k10
            t11 = 2.0 / dt + two_h * (a21 + a22 * a22 + det) * inv_scale + visc_tau + k11
            inv_det = 1.0 / (t00 * t11 - t01 * t10)
            res2 = a21 * ds + a22 * dq - (n_fr * u - s * inv_rho * dpdz)
            x = (t11 * dq - t01 * res2) * inv_det     # tau . strong residual (res1 = dQ/dz)
            y = (t00 * res2 - t10 * dq) * inv_det
            gy += w * y
            gm += w * (a21 * x + a22 * y)
            cxy = c21 * x + c22 * y
            c_a += w * na * cxy
            c_b += w * nb * cxy
    # mass: dt dN_a int(Q) - int(N_a dS);  momentum: dt dN_a int(F - nu Q') + int(N_a (dt G - dQ))
    flux1 *= 0.5 * dt
    flux2 *= 0.5 * dt
    r1a, r1b = -flux1 - half_h * m_a, flux1 - half_h * m_b
    r2a, r2b = -flux2 + half_h * g_a, flux2 + half_h * g_b
    if stabilize:
        gy *= 0.5 * dt
        gm *= 0.5 * dt
        r1a, r1b = r1a - gy, r1b + gy
        r2a, r2b = r2a - gm - dt * half_h * c_a, r2b + gm - dt * half_h * c_b
    return r1a, r2a, r1b, r2b


@njit(cache=True, error_model="numpy")
def add_element_residuals(u, u_star, el_node, el, wq, qp, friction, dt, stabilize, res):
    """Add every element's residual to ``res`` (its rows: S_a, Q_a, S_b, Q_b = 2 node_a + 0..3)."""
    for e in range(el_node.size):
        i = 2 * el_node[e]
        r = _element(u[i], u[i + 1], u[i + 2], u[i + 3], u_star[i], u_star[i + 1], u_star[i + 2], u_star[i + 3],
                     el[e], wq[e], qp, friction[e], dt, stabilize)
        res[i] += r[0]
        res[i + 1] += r[1]
        res[i + 2] += r[2]
        res[i + 3] += r[3]


@njit(cache=True, error_model="numpy")
def element_jacobians(u, u_star, el_node, el, wq, qp, friction, dt, stabilize, out):
    """d r_i / d U_k of every element by forward differences, into ``out`` (4, 4, n_el)
    [row i, column k, element] (the friction held fixed, as in Newton's residual)."""
    ue = np.empty(4)
    for e in range(el_node.size):
        i0 = 2 * el_node[e]
        for k in range(4):
            ue[k] = u[i0 + k]
        o = u_star[i0:i0 + 4]
        base = _element(ue[0], ue[1], ue[2], ue[3], o[0], o[1], o[2], o[3], el[e], wq[e], qp, friction[e], dt,
                        stabilize)
        for k in range(4):
            step = _FD_STEP * max(abs(ue[k]), 1e-3)
            keep = ue[k]
            ue[k] = keep + step
            pert = _element(ue[0], ue[1], ue[2], ue[3], o[0], o[1], o[2], o[3], el[e], wq[e], qp, friction[e], dt,
                            stabilize)
            ue[k] = keep
            for i in range(4):
                out[i, k, e] = (pert[i] - base[i]) / step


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
