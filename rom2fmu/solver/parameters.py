"""Block parameter values: constants and periodic time series, as the reference evaluates them.

A series is linearly interpolated at ``fmod(t, period)`` with ``period = t[-1] - t[0]``
(the reference does not shift by ``t[0]``); before ``t[0]`` it extends the first segment.
Steady mode replaces a series by the plain mean of its samples, as the reference's steady
start does.
"""
from __future__ import annotations

import math
from bisect import bisect_left
from dataclasses import dataclass

import numpy as np


@dataclass
class Series:
    """A time-dependent parameter ``values`` over ``times`` (periodic unless ``periodic`` is False)."""

    times: np.ndarray
    values: np.ndarray
    periodic: bool = True

    def __post_init__(self) -> None:
        # the samples as Python floats: ``at`` runs every step, and on floats (the same IEEE
        # operations, the same bits) it costs a fraction of numpy's per-scalar overhead
        self._times = np.asarray(self.times, dtype=float).tolist()
        self._values = np.asarray(self.values, dtype=float).tolist()

    @property
    def period(self) -> float:
        return float(self.times[-1] - self.times[0])

    @property
    def mean(self) -> float:
        """The reference's steady value: the unweighted mean of all samples."""
        return float(np.sum(self.values) / self.values.size)

    def at(self, t: float) -> float:
        """The value at time ``t``."""
        times, values = self._times, self._values
        rt = math.fmod(t, times[-1] - times[0]) if self.periodic else t
        k = bisect_left(times, rt)  # numpy's searchsorted(side="left")
        if k < len(times) and times[k] == rt:
            return values[k]
        if k >= len(times):
            k = len(times) - 1
        m = k - 1 if k else 1
        return values[m] + (values[k] - values[m]) / (times[k] - times[m]) * (rt - times[m])


def series_or_constant(value: object, times: object, periodic: bool = True) -> float | Series:
    """A JSON value (number, 1-list or list over ``times``) as a constant or a ``Series``."""
    if isinstance(value, list):
        if len(value) == 1:
            return float(value[0])
        return Series(np.asarray(times, dtype=float), np.asarray(value, dtype=float), periodic)
    return float(value)  # type: ignore[arg-type]
