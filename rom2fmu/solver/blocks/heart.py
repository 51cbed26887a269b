"""ClosedLoopHeartAndPulmonary: four chambers, four valves and the pulmonary circulation.

The lumped heart of Sankaran et al. (2012) as the reference implements it: atria with an
exponential passive curve and a cosine activation that wraps over the cycle boundary,
ventricles with a 25-mode Fourier elastance, ideal valves that close when the pressure
drops across them and their flow is not forward, and an RC pulmonary bed. Inlet: venous
return into the right atrium; outlet: the aorta.
"""
from __future__ import annotations

import numpy as np

from ..block import Block, Context, Params, Unknowns
from .activation import atrial_cosine, fourier_elastance

class ClosedLoopHeart(Block):
    types = ("ClosedLoopHeartAndPulmonary",)  # at most one per network (named CLH)
    internal = {name: name for name in (
        "V_RA", "Q_RA", "P_RV", "V_RV", "Q_RV", "P_pul", "P_LA", "V_LA", "Q_LA", "P_LV", "V_LV", "Q_LV")}
    time_dependent = True
    #: the closed-valve flows zeroed after each linear solve make results depend on the Newton path
    exact_newton = True
    #: valve positions (1 open, 0 closed) of the right atrium's, right ventricle's, left
    #: atrium's and left ventricle's outflow valves
    switch_names = ("open_RA", "open_RV", "open_LA", "open_LV")
    #: the reference zeroes a closed valve's flow after every linear solve
    zero_when_off = {"Q_RA": "open_RA", "Q_RV": "open_RV", "Q_LA": "open_LA", "Q_LV": "open_LV"}

    @classmethod
    def equations(cls, n_in: int, n_out: int) -> int:
        return 14

    def switches(self, u: Unknowns, p: Params, ctx: Context) -> dict[str, np.ndarray]:
        """A valve is closed when the pressure does not drop across it and its flow is not forward."""
        def valve(p_up, p_down, q):
            return np.where((p_up <= p_down) & (q <= 0.0), 0.0, 1.0)

        return {"open_RA": valve(u.P_in, u.P_RV, u.Q_RA), "open_RV": valve(u.P_RV, u.P_pul, u.Q_RV),
                "open_LA": valve(u.P_LA, u.P_LV, u.Q_LA), "open_LV": valve(u.P_LV, u.P_out, u.Q_LV)}

    #: the atrial activation and the unscaled ventricular elastance
    time_names = ("AA", "Elv_i")

    def time_values(self, p: Params, t: "float | np.ndarray") -> dict[str, "float | np.ndarray"]:
        """At ``t`` [s], or at a column of times (m, 1): rows over them (a network has at most
        one heart)."""
        T = self.period
        tc = np.fmod(t, T)
        return {"AA": atrial_cosine(tc, T, p.Tsa, p.tpwave), "Elv_i": fourier_elastance(tc, T)}

    def residuals(self, u: Unknowns, p: Params, ctx: Context) -> list:
        AA = p.AA
        Elv, Erv = p.Elv_i * p.Elv_s, p.Elv_i * p.Erv_s
        psi_ra = p.Kxp_ra * (np.exp((u.V_RA - p.Vaso_ra) * p.Kxv_ra) - 1.0)
        psi_la = p.Kxp_la * (np.exp((u.V_LA - p.Vaso_la) * p.Kxv_la) - 1.0)
        P_RA = u.P_in
        v5, v8, v12, v15 = p.open_RA, p.open_RV, p.open_LA, p.open_LV
        return [
            P_RA - AA * p.Emax_ra * u.V_RA + AA * p.Emax_ra * p.Vaso_ra + psi_ra * (AA - 1.0),
            p.Cpa * u.dP_out + u.Q_out - v15 * u.Q_LV,
            u.dV_RA - u.Q_in + v5 * u.Q_RA,
            p.Lra_v * u.dQ_RA - P_RA + u.P_RV + p.Rra_v * v5 * u.Q_RA,
            u.P_RV - Erv * u.V_RV + Erv * p.Vrv_u,
            u.dV_RV - v5 * u.Q_RA + v8 * u.Q_RV,
            p.Lrv_a * u.dQ_RV - u.P_RV + u.P_pul + p.Rrv_a * v8 * u.Q_RV,
            p.Cp * u.dP_pul + u.P_pul / p.Rpd - u.P_LA / p.Rpd - v8 * u.Q_RV,
            u.P_LA - AA * p.Emax_la * u.V_LA + AA * p.Emax_la * p.Vaso_la + psi_la * (AA - 1.0),
            u.dV_LA - v8 * u.Q_RV + v12 * u.Q_LA,
            p.Lla_v * u.dQ_LA - u.P_LA + u.P_LV + p.Rla_v * v12 * u.Q_LA,
            u.P_LV - Elv * u.V_LV + Elv * p.Vlv_u,
            u.dV_LV - v12 * u.Q_LA + v15 * u.Q_LV,
            p.Llv_a * u.dQ_LV + u.P_out - u.P_LV + p.Rlv_ao * v15 * u.Q_LV,
        ]
