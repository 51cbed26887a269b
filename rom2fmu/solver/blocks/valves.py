"""Heart valves: a resistance that switches between Rmin (open) and Rmax (closed)."""
from __future__ import annotations

import numpy as np

from ..block import Block, Context, Params, Unknowns
from ..dual import where


class ValveTanh(Block):
    """Smooth switch: R = Rmin + (Rmax - Rmin) s, s = (1 + tanh(k (P_out - P_in))) / 2.

    The unknown ``valve_status`` is s, as the reference defines it: 0 when the valve is
    open (forward pressure drop), 1 when it is closed.
    """

    types = ("ValveTanh",)
    internal = {"status": "valve_status"}

    @classmethod
    def equations(cls, n_in: int, n_out: int) -> int:
        return 3

    def residuals(self, u: Unknowns, p: Params, ctx: Context) -> list:
        closed = 0.5 * (1.0 + np.tanh(p.Steepness * (u.P_out - u.P_in)))
        return [
            u.P_in - u.P_out - (p.Rmin + (p.Rmax - p.Rmin) * closed) * u.Q_in,
            u.Q_in - u.Q_out,
            u.status - closed,
        ]


class PiecewiseValve(Block):
    """Hard switch on the pressure difference: R = Rmin if P_in > P_out else Rmax.

    As in the reference, the switch is frozen within a Newton iteration (no derivative).
    """

    types = ("PiecewiseValve",)

    @classmethod
    def equations(cls, n_in: int, n_out: int) -> int:
        return 2

    def residuals(self, u: Unknowns, p: Params, ctx: Context) -> list:
        R = where(u.P_out < u.P_in, p.Rmin, p.Rmax)
        return [u.P_in - u.P_out - R * u.Q_in, u.Q_in - u.Q_out]
