"""A sensitivity analysis's folder, written as a whole (``rom2fmu.atomic``: all files or none):

    DIR/indices.csv       output, parameter, S1, S1_conf, ST, ST_conf (one line per output and spec)
    DIR/indices.json      the same by output, with the design, the network's hash and the versions
    DIR/sobol.png         first- and total-order indices of the plotted outputs, bars with their intervals
    DIR/ensemble.parquet  the rows run (``output.write_ensemble``), with ensemble.json
"""
from __future__ import annotations

import fnmatch
import json
import math
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..atomic import atomic_path
from ..errors import InputError
from .output import network_hash, versions, write_ensemble

if TYPE_CHECKING:
    from .sobol_indices import SensitivityResult

#: outputs drawn by default: the mean pressure of each cap, at most this many panels
DEFAULT_PLOT = "P_*_mean"
MAX_PANELS = 12


def _number(x: float) -> float | None:
    return None if math.isnan(x) else x


def record(result: SensitivityResult) -> dict[str, Any]:
    by_output: dict[str, dict[str, dict[str, float | None]]] = {}
    for line in result.table.itertuples(index=False):
        by_output.setdefault(line.output, {})[line.parameter] = {
            "S1": _number(line.S1), "S1_conf": _number(line.S1_conf), "ST": _number(line.ST), "ST_conf": _number(line.ST_conf)}
    return {
        "network_sha256": network_hash(result.ensemble.network),
        "method": "Saltelli's design and Sobol first- and total-order estimators of SALib (SALib.sample.sobol, "
                  "SALib.analyze.sobol, calc_second_order=False); conf: half-width of the bootstrap interval",
        "vary": [s.text for s in result.specs], "base_samples": result.base_samples,
        "rows": len(result.ensemble.errors), "conf_level": result.conf_level,
        "settings": result.ensemble.settings, "constant_outputs": result.constant,
        "indices": by_output, "versions": {**versions(), "SALib": _version("SALib")},
    }


def _version(name: str) -> str:
    from importlib import metadata  # noqa: PLC0415

    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return "unknown"


def plotted(result: SensitivityResult, patterns: list[str] | None) -> list[str]:
    """The outputs the chart draws: those matching ``patterns`` (default ``DEFAULT_PLOT``) that
    vary, at most ``MAX_PANELS``; ``InputError`` for a pattern matching no output."""
    outputs = list(dict.fromkeys(result.table["output"]))
    chosen: list[str] = []
    for pattern in patterns or [DEFAULT_PLOT]:
        found = [o for o in outputs if fnmatch.fnmatchcase(o, pattern)]
        if not found:
            raise InputError(f"plot={pattern}: matches no output; the outputs are P_<cap>_min/mean/max and "
                             f"Q_<cap>_..., e.g. {outputs[0]}", option="plot")
        chosen += [o for o in found if o not in chosen and o not in result.constant]
    return chosen[:MAX_PANELS]


def write_sensitivity(result: SensitivityResult, folder: str | os.PathLike[str],
                      plot_outputs: list[str] | None = None) -> Path:
    """Write the folder (every file or none); returns it."""
    outputs = plotted(result, plot_outputs)
    target = Path(folder)
    with atomic_path(target) as tmp:
        tmp.mkdir()
        result.table.to_csv(tmp / "indices.csv", index=False, float_format="%.6g")
        (tmp / "indices.json").write_text(json.dumps(record(result), indent=2) + "\n")
        write_ensemble(result.ensemble, tmp / "ensemble.parquet")
        _chart(result, outputs, tmp / "sobol.png")
    return target


def _chart(result: SensitivityResult, outputs: list[str], path: Path) -> None:
    """One panel per output: per parameter its S1 and ST bars with their confidence half-widths."""
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    names = [s.path for s in result.specs]
    ncol = min(3, max(len(outputs), 1))
    nrow = max(math.ceil(len(outputs) / ncol), 1)
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 0.5 * len(names) * nrow + 1.6 * nrow), squeeze=False)
    y = np.arange(len(names))
    for ax, output in zip(axes.flat, outputs):
        idx = result.indices(output).loc[names]
        ax.barh(y - 0.2, idx["S1"], 0.4, xerr=idx["S1_conf"], color="tab:blue", label="first order S1")
        ax.barh(y + 0.2, idx["ST"], 0.4, xerr=idx["ST_conf"], color="tab:orange", label="total order ST")
        ax.set_yticks(y, names, fontsize=7)
        ax.invert_yaxis()
        low = (idx[["S1", "ST"]].to_numpy() - idx[["S1_conf", "ST_conf"]].to_numpy())
        high = (idx[["S1", "ST"]].to_numpy() + idx[["S1_conf", "ST_conf"]].to_numpy())
        ax.set_xlim(min(0.0, float(np.nanmin(low))) - 0.02, max(1.0, float(np.nanmax(high))) + 0.02)
        ax.set_title(output, fontsize=8)
        ax.tick_params(axis="x", labelsize=7)
    for ax in list(axes.flat)[len(outputs):]:
        ax.set_visible(False)
    if outputs:
        axes.flat[0].legend(fontsize=7, loc="lower right")
    fig.suptitle(f"Sobol indices ({len(result.ensemble.errors)} rows, Saltelli n = {result.base_samples}, "
                 f"{100 * result.conf_level:g} % intervals)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, format="png", dpi=110)
    plt.close(fig)
