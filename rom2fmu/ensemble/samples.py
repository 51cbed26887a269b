"""The sample table: rows are parameter sets, columns name parameters by path (``paths.py``).

A table is a pandas DataFrame or a CSV file. Its values are the parameters' values in the
network's units (absolute, not factors); a pattern column gives the same value to every
parameter it matches. Each column is resolved against the network once, before any run.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Union

import numpy as np
import pandas as pd

from ..errors import InputError
from ..network.model import Network
from .paths import ParameterRef, resolve, row_problem

SampleInput = Union[pd.DataFrame, str, "os.PathLike[str]"]


@dataclass
class Samples:
    """A sample table resolved against a network.

    ``columns``: the table's column names; ``refs``: per column, the parameters it sets;
    ``values``: (rows, columns) float array in the network's units.
    """

    columns: list[str]
    refs: list[list[ParameterRef]]
    values: np.ndarray

    def __len__(self) -> int:
        return self.values.shape[0]

    def row(self, i: int) -> dict[ParameterRef, float]:
        """The parameters row ``i`` sets, with their values."""
        return {ref: float(v) for refs, v in zip(self.refs, self.values[i]) for ref in refs}

    def problem(self, i: int) -> str | None:
        """Why row ``i`` cannot be run (a NaN, a negative resistance...), or None."""
        for refs, column, v in zip(self.refs, self.columns, self.values[i]):
            why = row_problem(refs[0], float(v))
            if why is not None:
                return why if len(refs) == 1 and refs[0].path == column else f"{column}: {why}"
        return None

    def frame(self) -> pd.DataFrame:
        return pd.DataFrame(self.values, columns=self.columns)


def read_table(samples: SampleInput) -> tuple[pd.DataFrame, str]:
    """The table and how messages name it (a CSV path is read with pandas)."""
    if isinstance(samples, pd.DataFrame):
        return samples, "samples"
    path = Path(samples)
    try:
        return pd.read_csv(path), str(path)
    except FileNotFoundError:
        raise InputError(f"{path}: no such sample file; give a CSV whose header names parameters (RCR_0.Rd,...)") from None
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as err:
        raise InputError(f"{path}: not a readable CSV sample table ({err}); one header line of parameter paths, "
                         "then one line of numbers per sample") from None


def resolve_samples(network: Network, samples: SampleInput) -> Samples:
    """Resolve every column of ``samples`` against ``network``; ``InputError`` naming the column
    for an unknown path, a pattern that matches nothing or is ambiguous, a non-numeric column,
    or two columns setting one parameter."""
    table, source = read_table(samples)
    if table.shape[1] == 0 or table.shape[0] == 0:
        raise InputError(f"{source}: the sample table is empty; give one column per parameter and one row per sample")
    columns = [str(c) for c in table.columns]
    refs = [resolve(network, c, source) for c in columns]
    owner: dict[ParameterRef, str] = {}
    for column, col_refs in zip(columns, refs):
        for ref in col_refs:
            if ref in owner:
                raise InputError(f"{source}: columns '{owner[ref]}' and '{column}' both set {ref.path}; "
                                 "narrow the pattern or drop one of them")
            owner[ref] = column
    values = np.empty(table.shape, dtype=float)
    for k, column in enumerate(table.columns):
        numeric = pd.to_numeric(table[column], errors="coerce")
        bad = numeric.isna() & table[column].notna()
        if bad.any():
            row = int(np.flatnonzero(bad.to_numpy())[0])
            raise InputError(f"{source}: column '{column}', row {row}: {table[column].iloc[row]!r} is not a number")
        values[:, k] = numeric.to_numpy(dtype=float)
    return Samples(columns, refs, values)
