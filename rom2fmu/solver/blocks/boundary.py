"""Boundary conditions at one vessel end: prescribed flow or pressure, resistance, Windkessel.

Each attaches to one node: ``P_in``/``Q_in`` when it feeds a vessel's inlet, ``P_out``/``Q_out``
when it drains a vessel's outlet (flow positive into the model at an inlet, out of it at an
outlet). ``port`` below picks whichever the instance has.
"""
from __future__ import annotations

from ..block import Block, Context, Params, Unknowns


def port(u: Unknowns) -> tuple:
    """(P, Q) of the single node a boundary condition sits on."""
    return (u.P_in, u.Q_in) if u.n_in else (u.P_out, u.Q_out)


class FlowBC(Block):
    """Q = Q(t)."""

    types = ("FLOW",)
    linear = True
    offset_params = ("Q",)

    @classmethod
    def equations(cls, n_in: int, n_out: int) -> int:
        return 1

    def residuals(self, u: Unknowns, p: Params, ctx: Context) -> list:
        return [port(u)[1] - p.Q]


class PressureBC(Block):
    """P = P(t)."""

    types = ("PRESSURE",)
    linear = True
    offset_params = ("P",)

    @classmethod
    def equations(cls, n_in: int, n_out: int) -> int:
        return 1

    def residuals(self, u: Unknowns, p: Params, ctx: Context) -> list:
        return [port(u)[0] - p.P]


class ResistanceBC(Block):
    """P = R(t) Q + Pd(t)."""

    types = ("RESISTANCE",)
    linear = True
    offset_params = ("Pd",)

    @classmethod
    def equations(cls, n_in: int, n_out: int) -> int:
        return 1

    def residuals(self, u: Unknowns, p: Params, ctx: Context) -> list:
        P, Q = port(u)
        return [P - p.R * Q - p.Pd]


class RCR(Block):
    """Three-element Windkessel: P = P_c + Rp Q, C dP_c/dt = Q - (P_c - Pd)/Rd.

    In steady mode the capacitance is zero, as in the reference's steady start.
    """

    types = ("RCR",)
    internal = {"P_c": "pressure_c"}
    linear = True
    offset_params = ("Pd",)
    steady_values = {"C": 0.0}

    @classmethod
    def equations(cls, n_in: int, n_out: int) -> int:
        return 2

    def residuals(self, u: Unknowns, p: Params, ctx: Context) -> list:
        P, Q = port(u)
        return [
            P - p.Rp * Q - u.P_c,
            p.Rd * Q - u.P_c - p.Rd * p.C * u.dP_c + p.Pd,
        ]


class ClosedLoopRCR(Block):
    """An RCR whose distal end is a node (draining into the heart in a closed loop)."""

    types = ("ClosedLoopRCR",)
    internal = {"P_c": "P_c"}
    linear = True
    steady_values = {"C": 0.0}

    @classmethod
    def equations(cls, n_in: int, n_out: int) -> int:
        return 3

    def residuals(self, u: Unknowns, p: Params, ctx: Context) -> list:
        return [
            p.C * u.dP_c - u.Q_in + u.Q_out,
            u.P_in - p.Rp * u.Q_in - u.P_c,
            u.P_c - u.P_out - p.Rd * u.Q_out,
        ]
