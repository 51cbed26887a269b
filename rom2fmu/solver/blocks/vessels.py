"""Vessel segments: Poiseuille resistance, wall compliance, blood inertia, stenosis loss."""
from __future__ import annotations

import numpy as np

from ..block import Block, Context, Params, Unknowns


class BloodVessel(Block):
    """R-C-L vessel with a stenosis loss ``S |Q_in| Q_in`` (C at the inlet, after the resistor).

    Pressure drop: P_in - P_out = (R + S|Q_in|) Q_in + L dQ_out/dt.
    Mass: Q_in - Q_out = C d/dt(P_in - (R + S|Q_in|) Q_in).
    """

    types = ("BloodVessel",)

    @classmethod
    def equations(cls, n_in: int, n_out: int) -> int:
        return 2

    def nonlinear_mask(self) -> np.ndarray:
        return np.array(self._params["stenosis_coefficient"]) != 0.0

    def residuals(self, u: Unknowns, p: Params, ctx: Context) -> list:
        R, C, L, S = p.R_poiseuille, p.C, p.L, p.stenosis_coefficient
        loss = S * abs(u.Q_in)
        return [
            u.P_in - u.P_out - (R + loss) * u.Q_in - L * u.dQ_out,
            u.Q_in - u.Q_out - C * u.dP_in + C * (R + 2.0 * loss) * u.dQ_in,
        ]


class BloodVesselCRL(BloodVessel):
    """C at the inlet, then R (+ stenosis on Q_out) and L: the compliance sees P_in directly."""

    types = ("BloodVesselCRL",)

    def residuals(self, u: Unknowns, p: Params, ctx: Context) -> list:
        R, C, L, S = p.R_poiseuille, p.C, p.L, p.stenosis_coefficient
        return [
            u.P_in - u.P_out - (R + S * abs(u.Q_out)) * u.Q_out - L * u.dQ_out,
            u.Q_in - u.Q_out - C * u.dP_in,
        ]


class BloodVesselRC(Block):
    """Parallel R-C: Cp dP_in/dt + (P_in - P_out)/Rpd = Q_in, no storage of flow."""

    types = ("BloodVesselRC",)
    linear = True

    @classmethod
    def equations(cls, n_in: int, n_out: int) -> int:
        return 2

    def residuals(self, u: Unknowns, p: Params, ctx: Context) -> list:
        return [
            p.Cp * u.dP_in + (u.P_in - u.P_out) / p.Rpd - u.Q_in,
            u.Q_in - u.Q_out,
        ]


class ChamberSphere(Block):
    """A spherical ventricle with a hyperelastic wall and active stress (Caruel et al.).

    Internal unknowns: wall displacement from ``radius0`` [cm], its velocity, wall stress,
    active stress and cavity volume. Activation rises at ``tsys`` and falls at ``tdias``
    with tanh steps of width ``steepness``.
    """

    types = ("ChamberSphere",)
    internal = {"r": "radius", "v": "velo", "S": "stress", "tau": "tau", "V": "volume"}
    time_dependent = True

    @classmethod
    def equations(cls, n_in: int, n_out: int) -> int:
        return 7

    #: the activation: active stress rate
    time_names = ("a",)

    def time_values(self, p: Params, t: float) -> dict[str, np.ndarray]:
        tc = np.fmod(t, self.period)
        rise = 0.5 * (1.0 + np.tanh((tc - p.tsys) / p.steepness))
        fall = 0.5 * (1.0 - np.tanh((tc - p.tdias) / p.steepness))
        f = rise * fall
        return {"a": p.alpha_max * f + p.alpha_min * (1.0 - f)}

    def residuals(self, u: Unknowns, p: Params, ctx: Context) -> list:
        r0, h0, a = p.radius0, p.thick0, p.a
        R = u.r + r0
        r0sq = r0 * r0
        R5, R6, r06 = R ** 5, R ** 6, r0sq ** 3
        # Mooney-Rivlin wall with viscosity eta, as the reference's current ChamberSphere
        elastic = 2.0 * (u.dr * p.eta * (R6 * R6 + 2.0 * r06 * r06)
                         + 2.0 * R5 * (R6 - r06) * (p.W1 * r0sq + p.W2 * R * R)) / (r0sq * R ** 11)
        return [
            p.rho * h0 * u.dv + R * (-u.P_out * R + u.S * h0) / r0sq,
            -u.S + u.tau + elastic,
            -u.dV + 4.0 * np.pi * u.v * R * R,
            u.dtau + np.abs(a) * u.tau - np.maximum(a, 0.0) * p.sigma_max,
            u.dr - u.v,
            u.Q_in - u.Q_out - u.dV,
            u.P_in - u.P_out,
        ]
