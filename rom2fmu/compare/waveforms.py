"""Cap waveforms over one cardiac cycle: the common form of every side of a comparison.

A 3D reference, a 0D result and an FMU run all become a ``CapWaveforms``. Conventions:
pressure in dyn/cm^2, flow in mL/s, flow positive *downstream*: into the model at the inlet
cap, out of the model at every outlet cap (the 0D solvers' own convention). Readers of files
with another sign convention convert on reading and say so.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rom2fmu.errors import InputError


@dataclass(frozen=True)
class BranchProfile:
    """Pressure along one branch of a model over the cycle (interior results).

    Attributes:
        path_cm: (m,) arc length from the start of the branch [cm], increasing.
        pressure: (m, n) pressure at each path station and time sample [dyn/cm^2].
    """

    path_cm: np.ndarray
    pressure: np.ndarray


@dataclass(frozen=True)
class CapWaveforms:
    """Pressure and flow per cap, sampled over one cycle.

    Attributes:
        time_s: (n,) sample times [s]; their phase in the cycle is ``time_s % period_s``.
        period_s: cardiac period [s].
        pressure: cap name -> (n,) pressure [dyn/cm^2].
        flow: cap name -> (n,) flow [mL/s], positive downstream (into the model at the
            inlet, out of it at the outlets).
        inlet: name of the inlet cap (its flow is prescribed, so flow metrics skip it).
        source: the file (or description) the waveforms came from, for messages.
        branches: branch name -> interior pressure profile, when the model has branches.
        notes: how the reader interpreted the input (sign convention, period), for reports.
    """

    time_s: np.ndarray
    period_s: float
    pressure: dict[str, np.ndarray]
    flow: dict[str, np.ndarray]
    inlet: str
    source: str
    branches: dict[str, BranchProfile] = field(default_factory=dict)
    notes: tuple[str, ...] = ()

    @property
    def caps(self) -> list[str]:
        """All cap names, inlet first, then the outlets in the order they were read."""
        return [self.inlet] + [name for name in self.pressure if name != self.inlet]

    def at_times(self, times_s: np.ndarray) -> "CapWaveforms":
        """These waveforms interpolated (periodically, linearly) at other sample times.

        The phase of ``times_s`` modulo the period is matched to the phase of our samples;
        there is no shift between the two.
        """
        phase = np.mod(self.time_s, self.period_s)

        def resample(y: np.ndarray) -> np.ndarray:
            if y.ndim == 1:
                return np.interp(times_s, phase, y, period=self.period_s)
            return np.stack([np.interp(times_s, phase, row, period=self.period_s) for row in y])

        return CapWaveforms(
            time_s=np.asarray(times_s, dtype=float),
            period_s=self.period_s,
            pressure={k: resample(v) for k, v in self.pressure.items()},
            flow={k: resample(v) for k, v in self.flow.items()},
            inlet=self.inlet,
            source=self.source,
            branches={k: BranchProfile(b.path_cm, resample(b.pressure)) for k, b in self.branches.items()},
            notes=self.notes,
        )


def last_cycle(time_s: np.ndarray, period_s: float, source: str) -> np.ndarray:
    """Indices of the samples in the last complete cycle of a time series.

    The window is ``(t_end - period, t_end]``, so a series that stores both ends of the
    cycle (t = 0 and t = T) keeps only one of them. Raises ``InputError`` when the series
    covers less than one period.
    """
    time_s = np.asarray(time_s, dtype=float)
    if time_s.size < 2 or not np.all(np.isfinite(time_s)):
        raise InputError(f"{source}: time: fewer than two finite time values; give a result over at least one cycle")
    t_end = float(time_s.max())
    tol = 1e-9 * max(1.0, abs(t_end))
    if t_end - float(time_s.min()) < period_s * (1.0 - 1e-6) - tol:
        raise InputError(
            f"{source}: time: covers {t_end - time_s.min():.6g} s, less than one period of {period_s:.6g} s; "
            "simulate at least one full cardiac cycle"
        )
    idx = np.flatnonzero(time_s > t_end - period_s + tol)
    return idx[np.argsort(time_s[idx], kind="stable")]


def finite_or_error(values: np.ndarray, source: str, item: str) -> np.ndarray:
    """``values`` as a float array, or ``InputError`` naming the first non-finite sample."""
    arr = np.asarray(values, dtype=float)
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        raise InputError(f"{source}: {item}: value {float(arr.flat[bad[0]])} at sample {bad[0]}; "
                         "every sample must be a finite number")
    return arr
