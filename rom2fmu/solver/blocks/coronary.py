"""Coronary outlets (Kim et al. 2010): arterial, intramyocardial and venous compartments.

Ra (Ra1) and Ram (Ra2) in series, arterial compliance Ca between them, intramyocardial
compliance Cim (Cc) loaded by the intramyocardial pressure Pim(t), venous Rv (Rv1) to P_v.
Unknown ``V_im``: the intramyocardial volume. The reference shifts Pim by its value and the
compliance pressure at the initial state (``Pim_0``, ``P_Cim_0``), so that a steady start
carries over smoothly; this block does the same.
"""
from __future__ import annotations

import numpy as np

from ...network.topology import HEART_NAME
from ..block import Block, Context, Params, Unknowns
from ..dual import value
from .boundary import port


def _coronary_residuals(u: Unknowns, p: Params, Ram, steady: bool, Rv_sum_steady) -> list:
    P, Q = port(u)
    dP, dQ = (u.dP_in, u.dQ_in) if u.n_in else (u.dP_out, u.dQ_out)
    Ra, Rv, Ca, Cim, Pv = p.Ra1, p.Rv1, p.Ca, p.Cc, p.P_v
    if steady:
        return [u.V_im, -P + Rv_sum_steady * Q + Pv]
    Pim0, Pcim0 = p.Pim_0, p.P_Cim_0
    return [
        Cim * Rv * Q - u.V_im - Ca * Cim * Rv * dP + Ra * Ca * Cim * Rv * dQ - Cim * Rv * u.dV_im
        + Cim * (-p.Pim + Pv + Pim0 - Pcim0),
        Cim * Rv * P - Cim * Rv * Ra * Q - (Rv + Ram) * u.V_im - Cim * Rv * Ram * u.dV_im
        + Ram * Cim * Pv - Cim * (Rv + Ram) * (p.Pim + Pcim0 - Pim0),
    ]


def _initial_compliance_state(u: Unknowns, p: Params, Ram) -> dict:
    P, Q = port(u)
    dP, dQ = (u.dP_in, u.dQ_in) if u.n_in else (u.dP_out, u.dQ_out)
    P_Ca = P - p.Ra1 * Q
    Q_am = Q - p.Ca * (dP - p.Ra1 * dQ)
    return {"P_Cim_0": P_Ca - Ram * Q_am, "Pim_0": p.Pim}


class Coronary(Block):
    """CORONARY: the open-loop coronary outlet."""

    types = ("CORONARY",)
    internal = {"V_im": "volume_im"}
    linear = True
    offset_params = ("Pim", "P_v")
    #: Pim and the intramyocardial compliance pressure at the initial state
    initial_params = ("Pim_0", "P_Cim_0")

    @classmethod
    def equations(cls, n_in: int, n_out: int) -> int:
        return 2

    def residuals(self, u: Unknowns, p: Params, ctx: Context) -> list:
        return _coronary_residuals(u, p, p.Ra2, ctx.steady, p.Ra1 + p.Ra2 + p.Rv1)

    def initial_state(self, u: Unknowns, p: Params) -> dict:
        return _initial_compliance_state(u, p, p.Ra2)


class CoronaryVarRes(Block):
    """CORONARY_VAR_RES: Ra2 varies between Ra2_min and Ra2_max with a cosine contraction
    (``T_vc`` long, then relaxation over ``T_vr``), once per cardiac cycle."""

    types = ("CORONARY_VAR_RES",)
    internal = {"V_im": "volume_im"}
    time_dependent = True
    initial_params = Coronary.initial_params

    @classmethod
    def equations(cls, n_in: int, n_out: int) -> int:
        return 2

    #: the intramyocardial resistance Ra2 at the time
    time_names = ("Ram",)

    def time_values(self, p: Params, t: float) -> dict[str, np.ndarray]:
        tc = np.fmod(t, self.period)
        Tvc, Tvr = p.T_vc, p.T_vr
        e = np.where(tc <= Tvc, 0.5 * (1.0 - np.cos(np.pi * tc / Tvc)),
                     np.where(tc <= Tvc + Tvr, 0.5 * (1.0 + np.cos(np.pi * (tc - Tvc) / Tvr)), 0.0))
        lo, hi = np.sqrt(p.Ra2_min), np.sqrt(p.Ra2_max)
        return {"Ram": (lo + (hi - lo) * e) ** 2}

    def residuals(self, u: Unknowns, p: Params, ctx: Context) -> list:
        return _coronary_residuals(u, p, p.Ram, ctx.steady, p.Ra1 + p.Ra2_min + p.Rv1)

    def initial_state(self, u: Unknowns, p: Params) -> dict:
        return _initial_compliance_state(u, p, p.Ra2_min)


class ClosedLoopCoronary(Block):
    """ClosedLoopCoronaryLeft/Right: a coronary bed loaded by the heart's ventricular pressure.

    The intramyocardial pressure is ``im * P_ventricle`` (iml with P_LV on the left, imr
    with P_RV on the right) read from the heart block ``CLH``; the outlet drains to the heart.
    """

    types = ("ClosedLoopCoronaryLeft", "ClosedLoopCoronaryRight")
    internal = {"V_im": "volume_im"}

    @classmethod
    def equations(cls, n_in: int, n_out: int) -> int:
        return 3

    def external(self, spec) -> dict[str, str]:
        return {"P_vent": f"P_LV:{HEART_NAME}" if spec.type == "ClosedLoopCoronaryLeft" else f"P_RV:{HEART_NAME}"}

    def bind(self, lookup) -> dict[str, np.ndarray]:
        """``im``: the heart's iml (left) or imr (right)."""
        return {"im": np.array([
            lookup(HEART_NAME, "iml" if s.type == "ClosedLoopCoronaryLeft" else "imr") for s in self.specs
        ], dtype=float)}

    def residuals(self, u: Unknowns, p: Params, ctx: Context) -> list:
        Ra, Ram, Rv, Ca, Cim = p.Ra, p.Ram, p.Rv, p.Ca, p.Cim
        # The reference leaves the heart pressure out of this equation's Jacobian; so do we,
        # because the heart's closed-valve flows depend on the Newton path (see heart.py).
        P_im = p.im * value(u.P_vent)
        return [
            -u.P_in + (Ra + Ram) * u.Q_in + u.P_out + Rv * u.Q_out - Ram * Ca * u.dP_in + Ram * Ra * Ca * u.dQ_in,
            u.Q_in - u.Q_out - Ca * u.dP_in + Ca * Ra * u.dQ_in - u.dV_im,
            Cim * u.P_out + Cim * Rv * u.Q_out - u.V_im - Cim * P_im,
        ]
