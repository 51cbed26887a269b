"""Junctions: mass conservation with continuous pressure, or with per-branch losses."""
from __future__ import annotations

from ..block import Block, Context, Params, Unknowns


class NormalJunction(Block):
    """Any number of inlets and outlets: all pressures equal, inflow equals outflow."""

    types = ("NORMAL_JUNCTION",)
    linear = True

    @classmethod
    def equations(cls, n_in: int, n_out: int) -> int:
        return n_in + n_out

    def residuals(self, u: Unknowns, p: Params, ctx: Context) -> list:
        pressures = u.inlets("P") + u.outlets("P")
        return [pressures[0] - other for other in pressures[1:]] + [sum(u.inlets("Q")) - sum(u.outlets("Q"))]


class BloodVesselJunction(Block):
    """One inlet, n outlets, each outlet branch with its own R, L and stenosis loss."""

    types = ("BloodVesselJunction",)

    @classmethod
    def equations(cls, n_in: int, n_out: int) -> int:
        return n_out + 1

    def nonlinear_mask(self):
        return (self._lists["stenosis_coefficient"] != 0.0).any(axis=1)

    def residuals(self, u: Unknowns, p: Params, ctx: Context) -> list:
        flows, pressures, rates = u.outlets("Q"), u.outlets("P"), u.outlets("Q", rate=True)
        eqs = [u.Q_in - sum(flows)]
        for i, (q, pr, dq) in enumerate(zip(flows, pressures, rates)):
            R, L, S = p.R_poiseuille[:, i], p.L[:, i], p.stenosis_coefficient[:, i]
            eqs.append(u.P_in - pr - (R + S * abs(q)) * q - L * dq)
        return eqs


class ResistiveJunction(Block):
    """A resistance from every port to a common internal pressure ``pressure_c``.

    The reference crashes on this block (scalar R segfaults, list R aborts); here ``R``
    is one value per port (inlets then outlets) or a single value for all of them.
    """

    types = ("resistive_junction",)
    internal = {"P_c": "pressure_c"}
    linear = True

    @classmethod
    def equations(cls, n_in: int, n_out: int) -> int:
        return n_in + n_out + 1

    def list_width(self) -> int:
        return self.n_in + self.n_out

    def residuals(self, u: Unknowns, p: Params, ctx: Context) -> list:
        R = p.R
        eqs = [pin - R[:, i] * qin - u.P_c for i, (pin, qin) in enumerate(zip(u.inlets("P"), u.inlets("Q")))]
        eqs += [u.P_c - pout - R[:, self.n_in + j] * qout
                for j, (pout, qout) in enumerate(zip(u.outlets("P"), u.outlets("Q")))]
        eqs.append(sum(u.inlets("Q")) - sum(u.outlets("Q")))
        return eqs
