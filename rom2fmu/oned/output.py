"""Result files of a 1D run: svOneDSolver's ``.dat`` layout, and one tidy CSV.

``<MODEL><segment>_{flow,area,pressure,Re,wss}.dat``: one row per finite-element node
(inlet to outlet), one column per saved time (the initial state first), space separated,
CGS. The CSV has one row per saved time and segment end: time_s, segment, end
(inlet/outlet), flow_ml_s, pressure_barye, pressure_mmhg, area_cm2, re, wss_dyn_cm2.
Both are written into a temporary folder that replaces the output folder as a whole.
"""
from __future__ import annotations

import io
import os
from pathlib import Path
from typing import Iterator

import numpy as np

from rom2fmu.atomic import atomic_path, output_path
from rom2fmu.errors import InputError
from rom2fmu.oned.deck_checks import SAFE_NAME_FIX, is_safe_file_part
from rom2fmu.oned.model import OneDModel
from rom2fmu.oned.solver import OneDResult
from rom2fmu.physics import MMHG

FIELDS = ("flow", "area", "pressure", "Re", "wss")


def _matrix_text(a: np.ndarray) -> str:
    buf = io.StringIO()
    np.savetxt(buf, a, fmt="%.12g", delimiter=" ")
    return buf.getvalue()


def _dat_texts(result: OneDResult) -> Iterator[tuple[str, str]]:
    """(file name, text) of the five ``.dat`` files of every segment."""
    for k, seg in enumerate(result.model.segments):
        fields = result.segment(k)
        for name in FIELDS:
            yield f"{result.model.name}{seg.name}_{name}.dat", _matrix_text(fields[name])


def write_dat(result: OneDResult, outdir: str | os.PathLike[str]) -> list[Path]:
    """Write the five ``.dat`` files of every segment into ``outdir``, each atomically;
    return their paths."""
    outdir = output_path(outdir)
    _check_names(result.model)
    outdir.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, text in _dat_texts(result):
        with atomic_path(outdir / name) as tmp:
            tmp.write_text(text)
        paths.append(outdir / name)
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
    """``.dat`` files and ``<MODEL>results.csv`` in ``outdir``, written into a temporary
    folder beside it that then replaces ``outdir`` as a whole, so that no file of an earlier
    run stays beside the new ones. An existing ``outdir`` is replaced only when it holds
    nothing but such results (``.dat``, ``*results.csv``, ``model.in``); anything else is an
    ``InputError`` (it would be deleted). Every file name is checked to stay inside ``outdir``."""
    outdir = output_path(outdir)
    _check_names(result.model)
    if outdir.exists() and not outdir.is_dir():
        raise InputError(f"{outdir}: is a file; give a folder for the 1D results (-o OUTDIR)")
    if outdir.is_dir():
        foreign = [p.name for p in outdir.iterdir() if not is_result_file(p)]
        if foreign:
            raise InputError(f"{outdir}: holds {len(foreign)} file(s) that are not 1D results (e.g. {foreign[0]!r}), "
                             "which replacing the folder would delete; give a new or empty folder")
    with atomic_path(outdir) as tmp:   # a target that cannot be written: one InputError
        tmp.mkdir()
        names = []
        for name, text in _dat_texts(result):   # a fresh folder: no file needs its own rename
            (tmp / name).write_text(text)
            names.append(name)
        names.append(write_csv(result, tmp / f"{result.model.name}results.csv").name)
    return [outdir / n for n in names]


def is_result_file(path: Path) -> bool:
    """Whether ``path`` is a file a 1D run writes into its folder (``.dat``, ``*results.csv``, ``model.in``)."""
    return path.is_file() and (path.suffix == ".dat" or path.name.endswith("results.csv") or path.name == "model.in")


def _check_names(model: OneDModel) -> None:
    """Model and segment names become file names: refuse any that could leave the folder."""
    for item, name in [("MODEL", model.name)] + [(f"SEGMENT {s.name}", s.name) for s in model.segments]:
        if not is_safe_file_part(name):
            raise InputError(f"{model.source}: {item}: name {name!r} is not a safe file-name part "
                             f"(it names the output files); {SAFE_NAME_FIX}")
