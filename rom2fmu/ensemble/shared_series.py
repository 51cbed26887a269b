"""One interpolation per time step for a time series that every copy of a chunk shares.

The copies of a block in a chunk (``batch.replicate``) carry the same time series (a FLOW
condition's table), or the same one scaled by the row's ``INFLOW.scale``. The solver evaluates
each instance's series on its own, every residual evaluation; with a hundred copies that
interpolation is most of a step. Here each copy's series becomes a ``SharedSeries``: the
row's factor times the original series evaluated once per time point for all copies (the
solver calls every copy at the same ``t``). Its ``times`` and ``values`` (what the steady start's
mean and the period read) stay the copy's own; its value at ``t`` differs from the copy's own
interpolation by rounding only (factor x interpolation against interpolation of the factor x values).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..network.model import Network
from ..solver.parameters import Series
from ..solver.simulator import Simulator
from .paths import SCALED_VALUE


@dataclass
class _Evaluated:
    """A series with its last evaluation kept: every copy asks for the same ``t`` in a row."""

    series: Series
    t: float = float("nan")
    value: float = 0.0

    def at(self, t: float) -> float:
        if t != self.t:
            self.t, self.value = t, self.series.at(t)
        return self.value


@dataclass
class SharedSeries(Series):
    """A copy's series: ``factor`` times the shared ``source`` at each time."""

    source: _Evaluated | None = field(default=None, repr=False)
    factor: float = 1.0

    def at(self, t: float) -> float:
        return self.factor * self.source.at(t)


def share_series(sim: Simulator, network: Network, scales: list[dict[str, float]], separator: str) -> int:
    """Make the copies' series in ``sim`` (a chunk of copies of ``network``, block ``X`` of copy
    ``k`` named ``X<separator>k``, its prescribed waveform scaled by ``scales[k].get(X, 1)``)
    evaluate their original once per time point; the number of series changed. A copy whose
    values are not exactly its factor times the original's is left alone."""
    originals = {b.name: b for group in (network.vessels, network.boundary_conditions, network.junctions,
                                         network.chambers, network.valves) for b in group}
    sources: dict[tuple[str, str], _Evaluated] = {}
    changed = 0
    for g in sim.assembly.groups:
        for i, name in enumerate(g.block.names):
            original, _, copy = name.rpartition(separator)
            block = originals.get(original)
            if block is None:
                continue
            for key, own in sim.series_parameters(name).items():
                base = np.asarray(block.values.get(key, ()), dtype=float)
                factor = scales[int(copy)].get(original, 1.0) if SCALED_VALUE.get(block.type) == key else 1.0
                if base.shape != own.values.shape or not np.array_equal(base * factor, own.values):
                    continue
                source = sources.get((original, key))
                if source is None:
                    source = sources[(original, key)] = _Evaluated(Series(own.times, base, own.periodic))
                g.block.set_parameter(i, key, SharedSeries(own.times, own.values, own.periodic, source, factor))
                changed += 1
    return changed
