"""Heart chambers as time-varying elastances: P = E(t) (V - V_rest(t)), with an outflow inertance."""
from __future__ import annotations

import numpy as np

from ..block import Block, Context, Params, Unknowns
from .activation import make_activation


class _ActivatedChamber(Block):
    """Common part: an activation A(t) per instance, from its ``activation_function``."""

    internal = {"Vc": "Vc"}
    time_dependent = True

    @classmethod
    def equations(cls, n_in: int, n_out: int) -> int:
        return 3

    def setup(self) -> None:
        self._activations = [make_activation(s.activation, self.period) if s.activation else None for s in self.specs]

    time_names = ("A",)

    def time_values(self, p: Params, t: "float | np.ndarray") -> dict[str, np.ndarray]:
        """A over the instances at ``t`` [s]; at a column of times (m, 1), rows over them (m, n)."""
        values = [a(t) for a in self._activations]
        return {"A": np.array(values) if isinstance(t, float) or np.ndim(t) == 0 else np.concatenate(values, axis=-1)}


class ChamberElastanceInductor(_ActivatedChamber):
    """E = Emin + (Emax - Emin) A, V_rest = Vrs + (1 - A)(Vrd - Vrs); inertance ``Impedance``."""

    types = ("ChamberElastanceInductor",)

    def setup(self) -> None:
        super().setup()
        for spec, act in zip(self.specs, self._activations):
            if act is None:
                raise ValueError(f"chamber '{spec.name}' needs an activation_function")

    def residuals(self, u: Unknowns, p: Params, ctx: Context) -> list:
        A = p.A
        E = (p.Emax - p.Emin) * A + p.Emin
        V_rest = (1.0 - A) * (p.Vrd - p.Vrs) + p.Vrs
        return [
            u.P_in - E * u.Vc + E * V_rest,
            u.P_in - u.P_out - p.Impedance * u.dQ_out,
            u.Q_in - u.Q_out - u.dVc,
        ]


class ChamberElastanceInductorExponential(_ActivatedChamber):
    """Active linear elastance blended with an exponential passive curve (the atria of the closed loop)."""

    types = ("ChamberElastanceInductorExponential",)

    def residuals(self, u: Unknowns, p: Params, ctx: Context) -> list:
        A = p.A
        passive = p.Kxp * (np.exp(p.Kxv * (u.Vc - p.Vaso)) - 1.0)
        return [
            u.P_in - A * p.Emax * u.Vc + A * p.Emax * p.Vaso + passive * (A - 1.0),
            u.P_in - u.P_out - p.Impedance * u.dQ_out,
            u.Q_in - u.Q_out - u.dVc,
        ]


class LinearElastanceChamber(_ActivatedChamber):
    """E = Epass + Emax A, no inertance."""

    types = ("LinearElastanceChamber",)

    def residuals(self, u: Unknowns, p: Params, ctx: Context) -> list:
        E = p.Epass + p.Emax * p.A
        return [
            u.P_in - E * u.Vc + E * p.Vrest,
            u.P_in - u.P_out,
            u.Q_in - u.Q_out - u.dVc,
        ]
