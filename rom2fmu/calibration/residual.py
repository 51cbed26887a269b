"""The calibration residual and its parameter Jacobian, from the solver's own block equations.

The calibrator does not simulate: it evaluates every block's residual at the observed
``y`` and ``dy`` (all observations at once) with the block's parameters as ``Dual``
numbers seeded on the fitted ones, so that one evaluation of ``Block.residuals`` gives the
residual and its exact derivative with respect to each fitted parameter. The physics is
the solver's (``rom2fmu.solver.blocks``); this module only feeds it. It is the one place
that touches the solver's block interface (``Block(...)``, ``Unknowns``, ``Params``,
``Context``, ``residuals``).

Each block's equations depend only on its own parameters, so the Jacobian is block
diagonal by block: a group of same-kind blocks returns its derivatives as a dense array
(equations, observations, blocks, fitted parameters) instead of a sparse matrix.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..network.topology import BlockSpec
from ..solver.block import Block, Context, Params, Unknowns, port_names
from ..solver.blocks import REGISTRY
from ..solver.dual import Dual
from .inputs import BlockSetup

#: where the equations are evaluated: the calibrated blocks do not depend on time
_CONTEXT = Context(t=0.0, steady=False, period=1.0)


@dataclass(frozen=True)
class Slot:
    """One calibratable number of a block: a parameter, or one outlet's entry of a list."""

    name: str
    column: int | None = None

    @property
    def label(self) -> str:
        return self.name if self.column is None else f"{self.name}[{self.column}]"


class _Columns:
    """A list parameter (one column per outlet) whose fitted columns are ``Dual`` numbers:
    the blocks read it as ``p.NAME[:, i]``."""

    def __init__(self, columns: list[Any]) -> None:
        self._columns = columns

    def __getitem__(self, key: tuple[slice, int]) -> Any:
        return self._columns[key[1]]


@dataclass
class Evaluation:
    """A group's residual, shape (equations, observations, blocks), and its derivatives
    with respect to the fitted slots, shape (equations, observations, blocks, fitted)."""

    residual: np.ndarray
    jacobian: np.ndarray


class BlockGroup:
    """Blocks of one kind, port count and fitted-parameter set, evaluated together."""

    def __init__(self, setups: list[BlockSetup], variable_index: dict[str, int]) -> None:
        first = setups[0]
        self.setups = setups
        self.names = [s.name for s in setups]
        kind = REGISTRY[first.type]
        if kind.internal:
            raise ValueError(f"{first.type} has internal unknowns, which calibration does not observe")
        specs = [BlockSpec(s.name, s.type, s.section, s.values) for s in setups]
        self.block: Block = kind(specs, first.n_in, first.n_out, _CONTEXT.period)
        self.n_equations = kind.equations(first.n_in, first.n_out)
        locals_ = port_names(first.n_in, first.n_out)
        self._rows = {name: k for k, name in enumerate(locals_)}
        self._columns = np.array([[variable_index[s.ports[k]] for s in setups] for k in range(len(locals_))])
        self.slots: list[Slot] = []
        for name, value in first.values.items():
            if isinstance(value, list):
                self.slots += [Slot(name, i) for i in range(len(value))]
            else:
                self.slots.append(Slot(name))
        self.fitted = [k for k, slot in enumerate(self.slots) if slot.name in first.active]
        #: start values, shape (blocks, slots)
        self.start = np.array([[self._value(s, slot) for slot in self.slots] for s in setups], dtype=float)

    @staticmethod
    def _value(setup: BlockSetup, slot: Slot) -> float:
        value = setup.values[slot.name]
        return float(value if slot.column is None else value[slot.column])

    @property
    def n_fitted(self) -> int:
        return len(self.fitted) * len(self.setups)

    def _params(self, values: np.ndarray) -> Params:
        """The block's parameter object, fitted slots as ``Dual`` numbers seeded by slot index."""
        fitted = set(self.fitted)
        entries: dict[str, Any] = {}
        for k, slot in enumerate(self.slots):
            column = values[:, k]
            entry = Dual(column, {k: 1.0}) if k in fitted else column
            if slot.column is None:
                entries[slot.name] = entry
            else:
                entries.setdefault(slot.name, []).append(entry)
        params = Params({})
        for name, entry in entries.items():
            setattr(params, name, _Columns(entry) if isinstance(entry, list) else entry)
        return params

    def evaluate(self, values: np.ndarray, y: np.ndarray, dy: np.ndarray) -> Evaluation:
        """Residual and Jacobian at parameter ``values`` (blocks, slots) and observations
        ``y``, ``dy`` (observations, variables)."""
        y_ports = [y[:, cols] for cols in self._columns]
        dy_ports = [dy[:, cols] for cols in self._columns]
        u = Unknowns(self._rows, y_ports, dy_ports, self.block.n_in, self.block.n_out)
        equations = self.block.residuals(u, self._params(values), _CONTEXT)
        shape = (y.shape[0], len(self.setups))
        residual = np.empty((len(equations), *shape))
        jacobian = np.zeros((len(equations), *shape, len(self.fitted)))
        for e, eq in enumerate(equations):
            if isinstance(eq, Dual):
                residual[e] = eq.val
                for a, k in enumerate(self.fitted):
                    if k in eq.grad:
                        jacobian[e, :, :, a] = eq.grad[k]
            else:
                residual[e] = eq
        return Evaluation(residual, jacobian)


def groups(setups: list[BlockSetup], variables: list[str]) -> list[BlockGroup]:
    """The blocks grouped by type, port counts and fitted parameters."""
    index = {name: k for k, name in enumerate(variables)}
    by_key: dict[tuple, list[BlockSetup]] = {}
    for s in setups:
        by_key.setdefault((s.type, s.n_in, s.n_out, s.active), []).append(s)
    return [BlockGroup(members, index) for members in by_key.values()]
