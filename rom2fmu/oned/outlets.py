"""Lumped outlet conditions: each gives the outlet flow as an affine function of the outlet
pressure for the coming time step, Q = g0 + g1 p, and advances its own states afterwards.

The states of RCR and CORONARY (capacitor pressures) obey linear ODEs; backward Euler makes
their new values affine in the new outlet pressure, so they are eliminated exactly from
the step's Newton system (static condensation: the same solution as carrying them as
unknowns, with a smaller matrix). Adding a condition is one class here and one line in
``OUTLET_MODELS``. Units CGS: R in barye s/mL, C in mL/barye.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from rom2fmu.oned.model import DataTable


class PeriodicTable:
    """A (t, value) table repeated with period = its last time, interpolated linearly (as
    svOneDSolver); before the first time it interpolates from the last value."""

    def __init__(self, times, values) -> None:
        times, values = np.asarray(times, float), np.asarray(values, float)
        self.period = float(times[-1])
        if times[0] > 0.0:
            times, values = np.concatenate([[0.0], times]), np.concatenate([[values[-1]], values])
        self.times, self.values = times, values

    def __call__(self, t: float) -> float:
        tm = t - math.floor(t / self.period) * self.period if self.period > 0 else 0.0
        return float(np.interp(tm, self.times, self.values))


@dataclass
class ResistanceOutlets:
    """Q = (p - Pd)/R. Table rows: R [, Pd]."""

    r: np.ndarray
    pd: np.ndarray

    @classmethod
    def from_tables(cls, tables: list[DataTable], **_) -> "ResistanceOutlets":
        return cls(np.array([t.values[0] for t in tables]),
                   np.array([t.values[1] if len(t.values) > 1 else 0.0 for t in tables]))

    def coefficients(self, t: float, dt: float, hist=(1.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
        return -self.pd / self.r, 1.0 / self.r

    def advance(self, p: np.ndarray, t: float, dt: float, hist=(1.0, 0.0)) -> None:
        """No state."""


@dataclass
class RCROutlets:
    """Windkessel: Q = (p - Pc)/Rp, C dPc/dt = Q - (Pc - Pd)/Rd. Table rows: Rp, C, Rd [, Pd].

    ``scheme`` "implicit": backward Euler on Pc (L-stable, default).
    ``scheme`` "convolution": svOneDSolver's exponential convolution of the outlet pressure,
    which uses the pressure up to the previous step only (one step behind); kept to
    reproduce the reference's numbers.
    Initial Pc = pref - Rp Q0 (the reference's choice).
    """

    rp: np.ndarray
    c: np.ndarray
    rd: np.ndarray
    pd: np.ndarray
    pc: np.ndarray
    scheme: str = "implicit"
    q0: np.ndarray | None = None
    pref: np.ndarray | None = None
    memory: np.ndarray = field(default=None)
    p_last: np.ndarray = field(default=None)
    pc_prev: np.ndarray = field(default=None)
    step: int = 0
    _cached_dt: float | None = None
    _cached: tuple = ()

    @classmethod
    def from_tables(cls, tables: list[DataTable], pref: np.ndarray, q0: np.ndarray,
                    rcr_scheme: str = "implicit", steady: bool = False, **_) -> "RCROutlets":
        """``steady``: start Pc at the steady state for outlet pressure ``pref`` instead."""
        v = [t.values for t in tables]
        rp, c, rd = (np.array([x[k] for x in v]) for k in range(3))
        pd = np.array([x[3] if len(x) > 3 else 0.0 for x in v])
        pc = pd + (pref - pd) * rd / (rp + rd) if steady else pref - rp * q0
        return cls(rp, c, rd, pd, pc=pc, scheme=rcr_scheme, q0=q0, pref=pref,
                   memory=np.zeros(len(v)), p_last=pref.copy(), pc_prev=pc.copy())

    def coefficients(self, t: float, dt: float, hist=(1.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
        """``dt`` and ``hist`` = (a_n, a_n-1) of the step's difference formula
        dX/dt ~ (X - a_n X_n - a_n-1 X_n-1)/dt (backward Euler (1, 0), BDF2 (4/3, -1/3) with 2/3 dt)."""
        if self.scheme == "convolution":
            alpha = (self.rp + self.rd) / (self.rp * self.rd * self.c)
            if self.step >= 1:
                decay = np.exp(-alpha * dt)
                self.memory = self.memory * decay + self.p_last / alpha * (1.0 - decay)
            rsum = self.rp + self.rd
            g0 = (-self.pd / rsum + (self.q0 - self.pref / self.rp + self.pd / rsum) * np.exp(-alpha * t)
                  - self.memory / (self.rp ** 2 * self.c))
            return g0, 1.0 / self.rp
        keep, const, from_p = self._implicit(dt)
        # Q = (p - Pc)/Rp with the new Pc = keep Pc_old + const + from_p p
        return -(keep * self._pc_old(hist) + const) / self.rp, (1.0 - from_p) / self.rp

    def _pc_old(self, hist) -> np.ndarray:
        return self.pc if hist[1] == 0.0 else hist[0] * self.pc + hist[1] * self.pc_prev

    def _implicit(self, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(keep, const, from_p) with the new Pc = keep Pc_old + const + from_p p, from the
        backward difference C (Pc - Pc_old)/dt = (p - Pc)/Rp - (Pc - Pd)/Rd; cached per ``dt``."""
        if self._cached_dt != dt:
            k = self.c / dt + 1.0 / self.rp + 1.0 / self.rd
            self._cached = (self.c / dt / k, self.pd / self.rd / k, 1.0 / (self.rp * k))
            self._cached_dt = dt
        return self._cached

    def advance(self, p: np.ndarray, t: float, dt: float, hist=(1.0, 0.0)) -> None:
        keep, const, from_p = self._implicit(dt)
        self.pc_prev, self.pc = self.pc, keep * self._pc_old(hist) + const + from_p * p
        self.p_last = p
        self.step += 1


@dataclass
class CoronaryOutlets:
    """Coronary bed (Kim et al. 2010): Ra1 - node 1 (Ca to ground) - Ra2 - node 2 (Cc to
    the intramyocardial pressure P_LV(t)) - Rv1 - venous pressure Pv.

    Table rows: Ra1, Ra2, Ca, Cc, Rv1, Pv (times < 0), then (t, P_LV) rows.
    Backward Euler on the capacitor pressures P1, P2; they start at the steady state for
    the reference pressure.
    """

    ra1: np.ndarray
    ra2: np.ndarray
    ca: np.ndarray
    cc: np.ndarray
    rv: np.ndarray
    pv: np.ndarray
    plv: list[PeriodicTable]
    p1: np.ndarray
    p2: np.ndarray
    p1_prev: np.ndarray | None = None
    p2_prev: np.ndarray | None = None

    @classmethod
    def from_tables(cls, tables: list[DataTable], pref: np.ndarray, dt_s: float = 0.0, **_) -> "CoronaryOutlets":
        par = np.array([t.values[:6] for t in tables])
        ra1, ra2, ca, cc, rv, pv = par.T
        plv = [PeriodicTable(t.times[6:], t.values[6:]) for t in tables]
        q = (pref - pv) / (ra1 + ra2 + rv)
        p1 = pref - q * ra1
        return cls(ra1, ra2, ca, cc, rv, pv, plv, p1=p1, p2=p1 - q * ra2, p1_prev=p1, p2_prev=p1 - q * ra2,
                   step_s=dt_s)

    def _p_lv(self, t: float) -> np.ndarray:
        return np.array([table(t) for table in self.plv])

    def _solve(self, t: float, dt: float, hist):
        """P1 = e0 + e1 p, P2 = f0 + f1 p for the step ending at t (difference formula
        ``dt``, ``hist`` as in :meth:`RCROutlets.coefficients`; its steps are ``step``)."""
        a, b = hist
        h = self.step_s
        p1_old = a * self.p1 + b * self.p1_prev
        # Cc d(P2 - P_LV)/dt: the old value of P2 - P_LV, plus P_LV now
        x_old = a * (self.p2 - self._p_lv(t - h)) + b * (self.p2_prev - self._p_lv(t - 2 * h)) + self._p_lv(t)
        m00 = self.ca / dt + 1.0 / self.ra1 + 1.0 / self.ra2
        m01 = -1.0 / self.ra2
        m11 = self.cc / dt + 1.0 / self.ra2 + 1.0 / self.rv
        b0 = self.ca / dt * p1_old
        b1 = self.cc / dt * x_old + self.pv / self.rv
        det = m00 * m11 - m01 * m01
        # inverse of [[m00, m01], [m01, m11]] applied to (b0 + p/Ra1, b1)
        e0, e1 = (m11 * b0 - m01 * b1) / det, m11 / (self.ra1 * det)
        f0, f1 = (m00 * b1 - m01 * b0) / det, -m01 / (self.ra1 * det)
        return e0, e1, f0, f1

    step_s: float = 0.0

    def coefficients(self, t: float, dt: float, hist=(1.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
        e0, e1, _, _ = self._solve(t, dt, hist)
        return -e0 / self.ra1, (1.0 - e1) / self.ra1

    def advance(self, p: np.ndarray, t: float, dt: float, hist=(1.0, 0.0)) -> None:
        e0, e1, f0, f1 = self._solve(t, dt, hist)
        self.p1_prev, self.p2_prev = self.p1, self.p2
        self.p1, self.p2 = e0 + e1 * p, f0 + f1 * p


OUTLET_MODELS = {"RESISTANCE": ResistanceOutlets, "RCR": RCROutlets, "CORONARY": CoronaryOutlets}
