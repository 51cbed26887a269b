"""Result files of a 1D run: svOneDSolver's ``.dat`` layout, and one tidy CSV.

``<MODEL><segment>_{flow,area,pressure,Re,wss}.dat``: one row per finite-element node
(inlet to outlet), one column per saved time (the initial state first), space separated,
CGS. The CSV has one row per saved time and segment end: time_s, segment, end
(inlet/outlet), flow_ml_s, pressure_barye, pressure_mmhg, area_cm2, re, wss_dyn_cm2.
Both are written atomically into the output folder.
"""
from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np

from rom2fmu.atomic import atomic_path
from rom2fmu.physics import MMHG
from rom2fmu.oned.solver import OneDResult

FIELDS = ("flow", "area", "pressure", "Re", "wss")


def _matrix_text(a: np.ndarray) -> str:
    buf = io.StringIO()
    np.savetxt(buf, a, fmt="%.12g", delimiter=" ")
    return buf.getvalue()


def write_dat(result: OneDResult, outdir: str | os.PathLike[str]) -> list[Path]:
    """Write the five ``.dat`` files of every segment into ``outdir``; return their paths."""
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    paths = []
    for k, seg in enumerate(result.model.segments):
        fields = result.segment(k)
        for name in FIELDS:
            path = outdir / f"{result.model.name}{seg.name}_{name}.dat"
            with atomic_path(path) as tmp:
                tmp.write_text(_matrix_text(fields[name]))
            paths.append(path)
    return paths


def write_csv(result: OneDResult, path: str | os.PathLike[str]) -> Path:
    """Write the tidy CSV of segment-end values (see module docstring)."""
    rows = []
    t = result.times_s
    for k, seg in enumerate(result.model.segments):
        f = result.segment(k)
        for end, node in (("inlet", 0), ("outlet", -1)):
            rows.append(np.column_stack([t, f["flow"][node], f["pressure"][node], f["pressure"][node] / MMHG,
                                         f["area"][node], f["Re"][node], f["wss"][node]]))
            rows[-1] = (seg.name, end, rows[-1])
    buf = io.StringIO()
    buf.write("time_s,segment,end,flow_ml_s,pressure_barye,pressure_mmhg,area_cm2,re,wss_dyn_cm2\n")
    order = np.argsort(np.tile(np.arange(t.size), len(rows)), kind="stable")
    lines = []
    for name, end, block in rows:
        for r in block:
            lines.append(f"{r[0]:.9g},{name},{end}," + ",".join(f"{v:.10g}" for v in r[1:]))
    lines = [lines[i] for i in order]
    buf.write("\n".join(lines) + "\n")
    path = Path(path)
    with atomic_path(path) as tmp:
        tmp.write_text(buf.getvalue())
    return path


def write_results(result: OneDResult, outdir: str | os.PathLike[str]) -> list[Path]:
    """``.dat`` files and ``<MODEL>results.csv`` in ``outdir``."""
    paths = write_dat(result, outdir)
    paths.append(write_csv(result, Path(outdir) / f"{result.model.name}results.csv"))
    return paths
