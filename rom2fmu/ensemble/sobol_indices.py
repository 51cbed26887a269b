"""Variance-based sensitivity: Sobol first- and total-order indices of every cap summary.

    result = sensitivity(net, ["RCR_*.Rd=lognormal(0,0.2)", "INFLOW.scale=uniform(0.8,1.2)"], n=256, seed=1)
    result.table          # output, parameter, S1, S1_conf, ST, ST_conf

SALib draws Saltelli's design (``SALib.sample.sobol``, scrambled Sobol points, first- and
total-order only: n (d + 2) rows for d specs), as points of the unit cube mapped to each spec's
factor by its inverse CDF (``design.design_from_points``: the indices of a factor do not change
under that one-to-one map); the rows run as one ensemble (``run.ensemble``, any executor); and
``SALib.analyze.sobol`` estimates the indices of each summary column with bootstrap confidence
intervals (``conf_level``, default 95 %). Sobol estimators are SALib's, not written here.

An index needs every row: a failed row is an ``InputError`` naming it (narrow the
distributions). A column that does not vary over the rows (the prescribed inflow's flow, an
output no spec reaches) has no indices: NaN, listed in ``constant``.
"""
from __future__ import annotations

import logging
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from ..errors import InputError
from .design import VarySpec, chosen_seed, design_from_points, resolve_specs
from .run import EnsembleResult, NetworkInput, ensemble, network_of
from .batch import check_replicable, fixed_cycles

log = logging.getLogger("rom2fmu")

#: relative spread (std / (1 + |mean|)) under which a column counts as constant
CONSTANT = 1e-12
INDEX_COLUMNS = ("S1", "S1_conf", "ST", "ST_conf")


@dataclass
class SensitivityResult:
    """The indices (``table``: one line per output column and parameter (spec path), the
    columns ``INDEX_COLUMNS``), the ensemble they come from and the outputs that did not vary."""

    table: pd.DataFrame
    ensemble: EnsembleResult
    specs: list[VarySpec]
    base_samples: int
    conf_level: float
    constant: list[str] = field(default_factory=list)

    def indices(self, output: str) -> pd.DataFrame:
        """The indices of one output column, by parameter."""
        return self.table[self.table["output"] == output].set_index("parameter")[list(INDEX_COLUMNS)]

    def write(self, folder, plot_outputs: list[str] | None = None):
        """Write the folder of files (``sobol_files.write_sensitivity``)."""
        from .sobol_files import write_sensitivity  # noqa: PLC0415

        return write_sensitivity(self, folder, plot_outputs)


def _salib():
    try:
        from SALib.analyze import sobol as analyze  # noqa: PLC0415 - the optional extra
        from SALib.sample import sobol as sample  # noqa: PLC0415
    except ImportError:
        raise InputError("sensitivity needs SALib: pip install 'rom2fmu[ensemble]' (or pip install SALib)") from None
    return sample, analyze


def sensitivity(network: NetworkInput, vary: list[str] | list[VarySpec], n: int, *, seed: int | None = None,
                conf_level: float = 0.95, resamples: int = 100, **run: Any) -> SensitivityResult:
    """Sobol indices of every cap summary of ``network`` to the factors of ``vary`` specs.

    ``n``: Saltelli's base samples (a power of two; rows run: n (d + 2)); ``seed``: the same
    seed, the same design and bootstrap; ``conf_level``, ``resamples``: SALib's bootstrap of
    the confidence intervals; ``run``: what ``ensemble`` takes besides (``cycles``,
    ``chunk_size``, ``executor``, ``scheduler``, ``progress``...).
    """
    sample, analyze = _salib()
    net = fixed_cycles(network_of(network), run.pop("cycles", None))
    check_replicable(net)
    specs, refs = resolve_specs(net, vary)
    if len(specs) < 2:
        raise InputError("vary=: Sobol indices share a variance among factors; give at least two specs", option="vary")
    if n < 2 or n & (n - 1):
        raise InputError(f"n={n}: Saltelli's design takes a power of two base samples (64, 256, 1024...)", option="n")
    problem = {"num_vars": len(specs), "names": [s.path for s in specs], "bounds": [[0.0, 1.0]] * len(specs)}
    seed = chosen_seed(seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # SALib's notes on the sample size, said by our n check
        points = sample.sample(problem, n, calc_second_order=False, scramble=True, seed=seed)
    design = design_from_points(net, specs, refs, points, "saltelli", seed)
    result = ensemble(net, design, **run)
    if result.failed:
        i = result.failed[0]
        raise InputError(f"sensitivity: {len(result.failed)} of {len(result.errors)} rows failed (row {i}: "
                         f"{result.errors[i]}); the indices need every row: narrow the distributions of vary=",
                         option="vary")
    lines, constant = [], []
    for k, column in enumerate(result.columns):
        y = result.summaries[:, k]
        if np.std(y) <= CONSTANT * (1.0 + abs(np.mean(y))):
            constant.append(column)
            lines += [(column, s.path, np.nan, np.nan, np.nan, np.nan) for s in specs]
            continue
        found = analyze.analyze(problem, y, calc_second_order=False, num_resamples=resamples, conf_level=conf_level,
                                seed=seed)
        lines += [(column, s.path, *(float(found[c][j]) for c in INDEX_COLUMNS)) for j, s in enumerate(specs)]
    if constant:
        log.info("sensitivity: %d of %d outputs do not vary over the rows (no indices): %s%s", len(constant),
                 len(result.columns), ", ".join(constant[:6]), "..." if len(constant) > 6 else "")
    table = pd.DataFrame(lines, columns=["output", "parameter", *INDEX_COLUMNS])
    return SensitivityResult(table, result, specs, n, conf_level, constant)
