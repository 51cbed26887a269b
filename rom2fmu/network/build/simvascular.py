"""SimVascular's boundary-condition files: ``inflow.flow``, ``rcrt.dat``, ``resistance.dat``, ``cort.dat``.

The formats: ``docs/boundary-conditions.md``. SimVascular writes these files in the model's
unit system: lengths in ``length_unit`` ("cm", "mm", "m" or "um"), mass in g, time in s, so a
mm model's flow is in mm^3/s, its pressures in g/(mm s^2) = 10 dyn/cm^2, its resistances in
g/(mm^4 s) = 1e4 dyn s/cm^5 and its capacitances in mm^4 s^2/g = 1e-4 cm^5/dyn. The readers
convert to CGS; ``flow_unit`` overrides the inflow's unit ("mL/s", "mm3/s", "m3/s", "L/min").
Text is read as UTF-8; NaN, inf or a non-number is an ``InputError`` naming the file and line.
"""
from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from rom2fmu import physics
from rom2fmu.errors import InputError
from rom2fmu.network.build.conditions import (
    RCR,
    Coronary,
    Inflow,
    Resistance,
    check_outlet,
    check_waveform,
    finite_number,
)
from rom2fmu.network.jsonfile import read_text

#: cm per length unit of a SimVascular model, as a power of ten (so that its powers are exact)
LENGTH_UNITS_CM_EXPONENT = {"cm": 0, "mm": -1, "m": 2, "um": -4}
#: mL/s per flow unit
FLOW_UNITS_ML_S = {"mL/s": 1.0, "mm3/s": 1.0e-3, "m3/s": 1.0e6, "L/min": physics.ML_PER_S_PER_L_PER_MIN}


def _cm_power(length_unit: str, power: int) -> float:
    """(cm per ``length_unit``) ** ``power``: 1e-3 for the mm^3 of a mm model's flow."""
    if length_unit not in LENGTH_UNITS_CM_EXPONENT:
        raise InputError(f"length_unit={length_unit!r}: unknown; use one of {', '.join(LENGTH_UNITS_CM_EXPONENT)}",
                         option="length_unit")
    return 10.0 ** (LENGTH_UNITS_CM_EXPONENT[length_unit] * power)


def _flow_ml_s(length_unit: str, flow_unit: str | None) -> float:
    """mL/s per unit of an inflow file: ``flow_unit``, else ``length_unit`` cubed per second."""
    if flow_unit is None:
        return _cm_power(length_unit, 3)
    if flow_unit not in FLOW_UNITS_ML_S:
        raise InputError(f"flow_unit={flow_unit!r}: unknown; use one of {', '.join(FLOW_UNITS_ML_S)}",
                         option="flow_unit")
    return FLOW_UNITS_ML_S[flow_unit]


def _number(token: str, where: str) -> float:
    return finite_number(token, where, text=True)


def _count(token: str, where: str) -> int:
    value = _number(token, where)
    if value != int(value) or value < 1:
        raise InputError(f"{where}: point count {token} is not a positive integer; give the number of "
                         "'t Pd' lines that follow (at least 1)")
    return int(value)


def _lines(path: Path, what: str) -> list[tuple[int, list[str]]]:
    """Non-empty, non-comment lines as (line number, tokens split on spaces and commas)."""
    out = []
    for k, raw in enumerate(read_text(path, what, f"a SimVascular {what}").splitlines(), start=1):
        text = raw.split("#", 1)[0].replace(",", " ").strip()
        if text:
            out.append((k, text.split()))
    return out


def _is_number(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def _add_unique(out: dict, name: str, bc: object, path: Path, line: int) -> None:
    if name in out:
        raise InputError(f"{path}: line {line}: face {name} appears twice; keep one block per face")
    out[name] = bc


def inflow_from_samples(t: np.ndarray, q: np.ndarray, source: str, sign: str = "auto") -> Inflow:
    """An ``Inflow`` from samples [s, mL/s]; ``sign`` "auto" flips a waveform with negative net volume.

    ``sign`` "positive" keeps the values (positive = into the model), "negative" flips them.
    """
    t = np.asarray(t, dtype=float)
    q = np.asarray(q, dtype=float)
    check_waveform(t, q, source)
    if sign not in ("auto", "positive", "negative"):
        raise InputError(f"{source}: sign {sign!r} unknown; use auto, positive or negative")
    net = float(np.trapezoid(q, t)) if len(t) > 1 else float(q[0])
    flip = sign == "negative" or (sign == "auto" and net < 0)
    return Inflow(t, -q if flip else q, source, flip)


def read_inflow(path: str | os.PathLike[str], sign: str = "auto", *, length_unit: str = "cm",
                flow_unit: str | None = None) -> Inflow:
    """Read an inflow file (``t Q`` per line, space or comma separated; Q in ``length_unit``^3/s
    or ``flow_unit``), in mL/s."""
    path = Path(path)
    scale = _flow_ml_s(length_unit, flow_unit)
    rows = []
    for k, tokens in _lines(path, "inflow file"):
        if len(tokens) != 2:
            raise InputError(f"{path}: line {k}: expected 't Q', found {len(tokens)} values; "
                             "give two numbers per line")
        rows.append([_number(x, f"{path}: line {k}") for x in tokens])
    if not rows:
        raise InputError(f"{path}: no 't Q' lines; give the inflow waveform")
    data = np.array(rows)
    return inflow_from_samples(data[:, 0], data[:, 1] * scale, str(path), sign)


def read_rcrt(path: str | os.PathLike[str], *, length_unit: str = "cm") -> dict[str, RCR]:
    """Read a ROM ``rcrt.dat``: a first line with the keyword, then per outlet a block
    ``n``, face name, Rp, C, Rd and ``n`` lines ``t Pd`` (Pd must be constant in time)."""
    path = Path(path)
    r, c4, p = _cm_power(length_unit, -4), _cm_power(length_unit, 4), _cm_power(length_unit, -1)
    lines = _lines(path, "rcrt.dat")
    if not lines:
        raise InputError(f"{path}: empty; give an rcrt.dat with one block per outlet")
    out: dict[str, RCR] = {}
    i = 1
    while i < len(lines):
        k, tok = lines[i]
        n_pd = _count(tok[0], f"{path}: line {k}")
        if i + 4 >= len(lines):
            raise InputError(f"{path}: line {k}: block ends early; each block needs the point count, "
                             "face name, Rp, C, Rd and the 't Pd' lines")
        kn, name = lines[i + 1]
        if len(name) != 1 or _is_number(name[0]):
            raise InputError(f"{path}: line {kn}: expected a face name, found {' '.join(name)!r}; "
                             "this reader takes the ROM variant of rcrt.dat, which names each face")
        rp, c, rd = (_number(lines[i + j][1][0], f"{path}: line {lines[i + j][0]}") for j in (2, 3, 4))
        pd_rows = lines[i + 5:i + 5 + n_pd]
        if len(pd_rows) != n_pd or any(len(row) != 2 for _, row in pd_rows):
            raise InputError(f"{path}: face {name[0]}: expected {n_pd} lines 't Pd' after Rd; fix the block")
        pds = [_number(row[1], f"{path}: line {kk}") for kk, row in pd_rows]
        if max(pds) != min(pds):
            raise InputError(f"{path}: face {name[0]}: distal pressure varies in time; "
                             "rom2fmu takes a constant Pd: give equal values")
        bc = check_outlet(RCR(rp * r, c * c4, rd * r, pds[0] * p), f"{path}: face {name[0]}")
        _add_unique(out, name[0], bc, path, kn)
        i += 5 + n_pd
    return out


def read_resistance(path: str | os.PathLike[str], *, length_unit: str = "cm") -> dict[str, Resistance]:
    """Read ``resistance.dat``: ``face R [Pd]`` per line."""
    path = Path(path)
    r, p = _cm_power(length_unit, -4), _cm_power(length_unit, -1)
    out: dict[str, Resistance] = {}
    for k, tok in _lines(path, "resistance.dat"):
        if len(tok) not in (2, 3) or _is_number(tok[0]):
            raise InputError(f"{path}: line {k}: expected 'face R [Pd]'; fix the line")
        vals = [_number(x, f"{path}: line {k}") for x in tok[1:]]
        bc = Resistance(vals[0] * r, vals[1] * p if len(vals) > 1 else 0.0)
        _add_unique(out, tok[0], check_outlet(bc, f"{path}: line {k}: face {tok[0]}"), path, k)
    return out


def coronary_from_coefficients(q: tuple[float, float, float], p: tuple[float, float, float],
                               b: tuple[float, float, float], where: str) -> tuple[float, ...]:
    """svSolver's coronary coefficients -> (Ra1, Ra2, Ca, Cc, Rv1).

    svSolver writes the lumped model (Ra - Ca - Ra2 - Cc with Pim - Rv1) as
    p0 P + p1 P' + p2 P'' = q0 Q + q1 Q' + q2 Q'' + b1 Pim' with
    q0 = Ra + Ra2 + Rv, q1 = Ra Ca (Ra2 + Rv) + Cc (Ra + Ra2) Rv, q2 = Ca Cc Ra Ra2 Rv,
    p1 = Ra2 Ca + Rv (Ca + Cc), p2 = Ca Cc Ra2 Rv, b1 = Cc Rv; this inverts it
    (after dividing by p0) and checks the one redundant equation (q1).
    """
    if p[0] == 0:
        raise InputError(f"{where}: coronary coefficient p0 is 0; svSolver's coronary model has "
                         "p0 = 1: fix p0")
    try:
        q0, q1, q2 = (x / p[0] for x in q)
        p1, p2 = p[1] / p[0], p[2] / p[0]
        b1 = b[1] / p[0]
        ra = q2 / p2
        ca = (p1 - b1) / (q0 - ra)
        ra2 = p2 / b1 / ca
        rv = q0 - ra - ra2
        cc = b1 / rv
        values = (ra, ra2, ca, cc, rv)
        q1_check = ra * ca * (ra2 + rv) + cc * (ra + ra2) * rv
    except (ZeroDivisionError, OverflowError):
        raise InputError(f"{where}: coronary coefficients are degenerate (a zero divisor or an "
                         "overflow); check q0..b2") from None
    if (not all(math.isfinite(v) and v > 0 for v in values) or not math.isfinite(q1_check)
            or abs(q1_check - q1) > 1e-6 * abs(q1)):
        raise InputError(f"{where}: coronary coefficients do not come from positive Ra, Ra2, Ca, "
                         "Cc, Rv (q1 mismatch or a non-positive value); check q0..b2")
    return values


def read_coronary(path: str | os.PathLike[str], p_v: float = 0.0, *,
                  length_unit: str = "cm") -> dict[str, Coronary]:
    """Read a ROM ``cort.dat``: a keyword line, then per outlet the keyword, the face name,
    q0 q1 q2 p0 p1 p2 b0 b1 b2 dQinidT dPinidT (one per line) and ``t Pim`` lines.

    ``p_v`` is the venous pressure [dyn/cm^2] (the file has none).
    """
    path = Path(path)
    r, c4, p = _cm_power(length_unit, -4), _cm_power(length_unit, 4), _cm_power(length_unit, -1)
    lines = _lines(path, "cort.dat")
    if not lines:
        raise InputError(f"{path}: empty; give a cort.dat with one block per outlet")
    keyword = lines[0][1][0]
    starts = [i for i, (_, tok) in enumerate(lines) if i > 0 and tok == [keyword]]
    if not starts:
        raise InputError(f"{path}: no outlet blocks (lines holding only {keyword}); fix the file")
    out: dict[str, Coronary] = {}
    for n, i in enumerate(starts):
        block = lines[i + 1:(starts[n + 1] if n + 1 < len(starts) else len(lines))]
        if (len(block) < 13 or len(block[0][1]) != 1 or _is_number(block[0][1][0])
                or any(len(tok) != 1 for _, tok in block[1:12])):
            raise InputError(f"{path}: line {lines[i][0]}: block needs a face name, 11 coefficients "
                             "(one per line) and 't Pim' lines; this reader takes the ROM variant that "
                             "names faces")
        name = block[0][1][0]
        coef = [_number(tok[0], f"{path}: line {k}") for k, tok in block[1:12]]
        where = f"{path}: face {name}"
        ra1, ra2, ca, cc, rv1 = coronary_from_coefficients(tuple(coef[0:3]), tuple(coef[3:6]),
                                                           tuple(coef[6:9]), where)
        pim = block[12:]
        if any(len(tok) != 2 for _, tok in pim):
            raise InputError(f"{where}: expected 't Pim' lines after the coefficients; fix the block")
        tp = np.array([[_number(x, f"{path}: line {k}") for x in tok] for k, tok in pim])
        check_waveform(tp[:, 0], tp[:, 1], where)
        bc = Coronary(ra1 * r, ra2 * r, ca * c4, cc * c4, rv1 * r, p_v,
                      tuple(tp[:, 0]), tuple(tp[:, 1] * p))
        _add_unique(out, name, check_outlet(bc, where), path, block[0][0])
    return out
