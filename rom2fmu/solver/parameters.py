"""Block parameter values: constants and periodic time series, as the reference evaluates them.

A series is linearly interpolated at ``fmod(t, period)`` with ``period = t[-1] - t[0]``
(the reference does not shift by ``t[0]``); before ``t[0]`` it extends the first segment.
Steady mode replaces a series by the plain mean of its samples, as the reference's steady
start does.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass
class Series:
    """A time-dependent parameter ``values`` over ``times`` (periodic unless ``periodic`` is False)."""

    times: np.ndarray
    values: np.ndarray
    periodic: bool = True

    @property
    def period(self) -> float:
        return float(self.times[-1] - self.times[0])

    @property
    def mean(self) -> float:
        """The reference's steady value: the unweighted mean of all samples."""
        return float(np.sum(self.values) / self.values.size)

    def at(self, t: float) -> float:
        """The value at time ``t``."""
        rt = math.fmod(t, self.period) if self.periodic else t
        times, values = self.times, self.values
        k = int(np.searchsorted(times, rt, side="left"))
        if k < times.size and times[k] == rt:
            return float(values[k])
        if k >= times.size:
            k = times.size - 1
        m = k - 1 if k else 1
        return float(values[m] + (values[k] - values[m]) / (times[k] - times[m]) * (rt - times[m]))


def series_or_constant(value: object, times: object, periodic: bool = True) -> float | Series:
    """A JSON value (number, 1-list or list over ``times``) as a constant or a ``Series``."""
    if isinstance(value, list):
        if len(value) == 1:
            return float(value[0])
        return Series(np.asarray(times, dtype=float), np.asarray(value, dtype=float), periodic)
    return float(value)  # type: ignore[arg-type]
