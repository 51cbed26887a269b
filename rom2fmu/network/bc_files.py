"""Boundary conditions: SimVascular's files, rom2fmu's own JSON/YAML format, documented defaults.

Everything here is plain data in CGS units (dyn/cm^2, mL/s, dyn s/cm^5, cm^5/dyn), keyed by
cap name. The format of each file and of the defaults: ``docs/boundary-conditions.md``.

* ``read_inflow``: ``t Q`` lines; a waveform whose net volume per cycle is negative uses
  svSolver's convention (negative = into the model) and is flipped, and the flip is stated.
* ``read_rcrt`` / ``read_resistance`` / ``read_coronary``: SimVascular's ROM files
  ``rcrt.dat``, ``resistance.dat``, ``cort.dat`` (with face names).
* ``read_bc_file``: rom2fmu's format (``.json``, ``.yaml``/``.yml``).
* ``default_outlets`` / ``default_inflow``: what ``--default-outlets`` fills in.
Every number read is checked: NaN, inf or a non-number is an ``InputError`` naming the file
and line.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Union

import numpy as np

from rom2fmu import physics
from rom2fmu.errors import InputError
from rom2fmu.network.jsonfile import read_json

MMHG = physics.MMHG
"""1 mmHg in dyn/cm^2."""


@dataclass(frozen=True)
class Inflow:
    """Prescribed inlet flow, positive into the model.

    Attributes:
        t_s: sample times [s], increasing; the period is ``t_s[-1] - t_s[0]``.
        q_ml_s: flow at those times [mL/s].
        source: where it came from (file name or "constant"), for reports.
        flipped: True when the file used the negative-into-the-model convention.
    """

    t_s: np.ndarray
    q_ml_s: np.ndarray
    source: str = ""
    flipped: bool = False

    @property
    def period_s(self) -> float:
        return float(self.t_s[-1] - self.t_s[0])

    @property
    def mean_ml_s(self) -> float:
        """Time-averaged flow over one period (trapezoidal) [mL/s]."""
        if len(self.t_s) < 2 or self.period_s <= 0:
            return float(self.q_ml_s[0])
        return float(np.trapezoid(self.q_ml_s, self.t_s) / self.period_s)


@dataclass(frozen=True)
class RCR:
    """Three-element Windkessel: proximal resistance, capacitance, distal resistance, distal pressure."""

    Rp: float
    C: float
    Rd: float
    Pd: float = 0.0


@dataclass(frozen=True)
class Resistance:
    """Resistance to a distal pressure."""

    R: float
    Pd: float = 0.0


@dataclass(frozen=True)
class Coronary:
    """Coronary outlet (Kim et al. 2010) in svZeroDSolver's parameters.

    Ra1 arterial, Ra2 micro-arterial, Rv1 venous resistance; Ca arterial, Cc intramyocardial
    capacitance; P_v venous pressure; Pim intramyocardial pressure at times t (periodic).
    """

    Ra1: float
    Ra2: float
    Ca: float
    Cc: float
    Rv1: float
    P_v: float
    t: tuple[float, ...]
    Pim: tuple[float, ...]


OutletBC = Union[RCR, Resistance, Coronary]


@dataclass
class BoundaryConditions:
    """The inflow and one condition per outlet cap, plus what was decided along the way.

    Attributes:
        inflow: inlet flow (``None`` until given).
        outlets: cap name -> condition.
        sources: cap name -> where its condition came from (file or "default").
        notes: sentences for the user (sign flips, defaults chosen), printed by the CLI.
    """

    inflow: Inflow | None = None
    outlets: dict[str, OutletBC] = field(default_factory=dict)
    sources: dict[str, str] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    def add_outlets(self, conditions: dict[str, OutletBC], source: str) -> None:
        """Add conditions from ``source``; a cap given twice is an error naming both sources."""
        for cap, bc in conditions.items():
            if cap in self.outlets:
                raise InputError(f"{source}: cap {cap}: already has a condition from "
                                 f"{self.sources[cap]}; give each cap one condition")
            self.outlets[cap] = bc
            self.sources[cap] = source

    def set_inflow(self, inflow: Inflow) -> None:
        if self.inflow is not None:
            raise InputError(f"{inflow.source}: inflow already given by {self.inflow.source}; "
                             "give the inflow once (--inflow or the 'inflow' key of --bc)")
        self.inflow = inflow
        if inflow.flipped:
            self.notes.append(
                f"inflow {inflow.source}: net flow is negative, so the file uses svSolver's sign "
                "convention (negative = into the model); flipped to positive into the model")

    def check_caps(self, inlet: str, outlets: list[str], allow_missing: bool = False) -> list[str]:
        """Check conditions against the model's caps; return the outlets still without one.

        A condition for an unknown cap, or for the inlet, is an error; so is an outlet without
        a condition unless ``allow_missing``.
        """
        for cap in self.outlets:
            if cap == inlet:
                raise InputError(f"{self.sources[cap]}: cap {cap}: is the inlet, which takes the "
                                 "inflow; remove its outlet condition or name another inlet (--inlet)")
            if cap not in outlets:
                raise InputError(f"{self.sources[cap]}: cap {cap}: no such outlet in the model; "
                                 f"outlets are {', '.join(outlets)}")
        missing = [cap for cap in outlets if cap not in self.outlets]
        if missing and not allow_missing:
            raise InputError(
                f"cap {missing[0]}: no boundary condition"
                + (f" (nor for {', '.join(missing[1:])})" if len(missing) > 1 else "")
                + "; give one with --bc, --rcrt, --resistance or --coronary, "
                  "or use --default-outlets")
        return missing


# --------------------------------------------------------------------------- number parsing

def _number(token: str, where: str) -> float:
    try:
        value = float(token)
    except ValueError:
        raise InputError(f"{where}: {token!r} is not a number; fix the value") from None
    if not math.isfinite(value):
        raise InputError(f"{where}: value {token} is not finite; give a finite number")
    return value


def _lines(path: Path) -> list[tuple[int, list[str]]]:
    """Non-empty, non-comment lines as (line number, tokens split on spaces and commas)."""
    if not path.is_file():
        raise InputError(f"{path}: file not found; check the path")
    out = []
    for k, raw in enumerate(path.read_text().splitlines(), start=1):
        text = raw.split("#", 1)[0].replace(",", " ").strip()
        if text:
            out.append((k, text.split()))
    return out


def _waveform(t: np.ndarray, q: np.ndarray, where: str) -> None:
    if len(t) < 1:
        raise InputError(f"{where}: no samples; give 't Q' lines")
    if len(t) > 1 and not np.all(np.diff(t) > 0):
        k = int(np.argmin(np.diff(t) > 0)) + 1
        raise InputError(f"{where}: time {t[k]} at sample {k + 1} does not increase; sort the samples by time")


# --------------------------------------------------------------------------- SimVascular files

def inflow_from_samples(t: np.ndarray, q: np.ndarray, source: str, sign: str = "auto") -> Inflow:
    """An ``Inflow`` from samples; ``sign`` "auto" flips a waveform with negative net volume.

    ``sign`` "positive" keeps the values (positive = into the model), "negative" flips them.
    """
    t = np.asarray(t, dtype=float)
    q = np.asarray(q, dtype=float)
    _waveform(t, q, source)
    if sign not in ("auto", "positive", "negative"):
        raise InputError(f"{source}: sign {sign!r} unknown; use auto, positive or negative")
    if len(t) > 1:
        net = float(np.trapezoid(q, t))
    else:
        net = float(q[0])
    flip = sign == "negative" or (sign == "auto" and net < 0)
    return Inflow(t, -q if flip else q, source, flip)


def read_inflow(path: str | os.PathLike[str], sign: str = "auto") -> Inflow:
    """Read an inflow file (``t Q`` per line, space or comma separated, mL/s)."""
    path = Path(path)
    rows = []
    for k, tokens in _lines(path):
        if len(tokens) != 2:
            raise InputError(f"{path}: line {k}: expected 't Q', found {len(tokens)} values; "
                             "give two numbers per line")
        rows.append([_number(x, f"{path}: line {k}") for x in tokens])
    if not rows:
        raise InputError(f"{path}: no 't Q' lines; give the inflow waveform")
    data = np.array(rows)
    return inflow_from_samples(data[:, 0], data[:, 1], str(path), sign)


def read_rcrt(path: str | os.PathLike[str]) -> dict[str, RCR]:
    """Read a ROM ``rcrt.dat``: a first line with the keyword, then per outlet a block
    ``n``, face name, Rp, C, Rd and ``n`` lines ``t Pd`` (Pd must be constant in time)."""
    path = Path(path)
    lines = _lines(path)
    if not lines:
        raise InputError(f"{path}: empty; give an rcrt.dat with one block per outlet")
    out: dict[str, RCR] = {}
    i = 1
    while i < len(lines):
        k, tok = lines[i]
        n_pd = int(_number(tok[0], f"{path}: line {k}"))
        if i + 4 >= len(lines):
            raise InputError(f"{path}: line {k}: block ends early; each block needs the point count, "
                             "face name, Rp, C, Rd and the 't Pd' lines")
        kn, name = lines[i + 1]
        if len(name) != 1 or _is_number(name[0]):
            raise InputError(f"{path}: line {kn}: expected a face name, found {' '.join(name)!r}; "
                             "this reader takes the ROM variant of rcrt.dat, which names each face")
        rp, c, rd = (_number(lines[i + j][1][0], f"{path}: line {lines[i + j][0]}") for j in (2, 3, 4))
        pd_rows = lines[i + 5:i + 5 + n_pd]
        if len(pd_rows) != n_pd or any(len(r) != 2 for _, r in pd_rows):
            raise InputError(f"{path}: face {name[0]}: expected {n_pd} lines 't Pd' after Rd; fix the block")
        pds = [_number(r[1], f"{path}: line {kk}") for kk, r in pd_rows]
        if max(pds) != min(pds):
            raise InputError(f"{path}: face {name[0]}: distal pressure varies in time; "
                             "rom2fmu takes a constant Pd: give equal values")
        _add_unique(out, name[0], RCR(rp, c, rd, pds[0] if pds else 0.0), path, kn)
        i += 5 + n_pd
    return out


def read_resistance(path: str | os.PathLike[str]) -> dict[str, Resistance]:
    """Read ``resistance.dat``: ``face R [Pd]`` per line."""
    path = Path(path)
    out: dict[str, Resistance] = {}
    for k, tok in _lines(path):
        if len(tok) not in (2, 3):
            raise InputError(f"{path}: line {k}: expected 'face R [Pd]'; fix the line")
        vals = [_number(x, f"{path}: line {k}") for x in tok[1:]]
        _add_unique(out, tok[0], Resistance(*vals), path, k)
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
    q0, q1, q2 = (x / p[0] for x in q)
    p1, p2 = p[1] / p[0], p[2] / p[0]
    b1 = b[1] / p[0]
    try:
        ra = q2 / p2
        ca = (p1 - b1) / (q0 - ra)
        ra2 = p2 / b1 / ca
        rv = q0 - ra - ra2
        cc = b1 / rv
    except ZeroDivisionError:
        raise InputError(f"{where}: coronary coefficients are degenerate (a zero divisor); "
                         "check q0..b2") from None
    values = (ra, ra2, ca, cc, rv)
    q1_check = ra * ca * (ra2 + rv) + cc * (ra + ra2) * rv
    if min(values) <= 0 or abs(q1_check - q1) > 1e-6 * abs(q1):
        raise InputError(f"{where}: coronary coefficients do not come from positive Ra, Ra2, Ca, "
                         "Cc, Rv (q1 mismatch or a non-positive value); check q0..b2")
    return values


def read_coronary(path: str | os.PathLike[str], p_v: float = 0.0) -> dict[str, Coronary]:
    """Read a ROM ``cort.dat``: a keyword line, then per outlet the keyword, the face name,
    q0 q1 q2 p0 p1 p2 b0 b1 b2 dQinidT dPinidT (one per line) and ``t Pim`` lines."""
    path = Path(path)
    lines = _lines(path)
    if not lines:
        raise InputError(f"{path}: empty; give a cort.dat with one block per outlet")
    keyword = lines[0][1][0]
    starts = [i for i, (_, tok) in enumerate(lines) if i > 0 and tok == [keyword]]
    if not starts:
        raise InputError(f"{path}: no outlet blocks (lines holding only {keyword}); fix the file")
    out: dict[str, Coronary] = {}
    for n, i in enumerate(starts):
        block = lines[i + 1:(starts[n + 1] if n + 1 < len(starts) else len(lines))]
        if len(block) < 13 or len(block[0][1]) != 1 or _is_number(block[0][1][0]):
            raise InputError(f"{path}: line {lines[i][0]}: block needs a face name, 11 coefficients "
                             "and 't Pim' lines; this reader takes the ROM variant that names faces")
        name = block[0][1][0]
        coef = [_number(tok[0], f"{path}: line {k}") for k, tok in block[1:12]]
        where = f"{path}: face {name}"
        ra1, ra2, ca, cc, rv1 = coronary_from_coefficients(tuple(coef[0:3]), tuple(coef[3:6]),
                                                           tuple(coef[6:9]), where)
        pim = block[12:]
        if any(len(tok) != 2 for _, tok in pim):
            raise InputError(f"{where}: expected 't Pim' lines after the coefficients; fix the block")
        tp = np.array([[_number(x, f"{path}: line {k}") for x in tok] for k, tok in pim])
        _waveform(tp[:, 0], tp[:, 1], where)
        _add_unique(out, name, Coronary(ra1, ra2, ca, cc, rv1, p_v, tuple(tp[:, 0]), tuple(tp[:, 1])),
                    path, block[0][0])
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


# --------------------------------------------------------------------------- rom2fmu's format

_PRESSURE_UNITS = {"dyn/cm2": 1.0, "mmHg": MMHG}
_FIELDS = {"RCR": ("Rp", "C", "Rd"), "RESISTANCE": ("R",), "CORONARY": ("Ra1", "Ra2", "Ca", "Cc", "Rv1")}
_OPTIONAL = {"RCR": ("Pd",), "RESISTANCE": ("Pd",), "CORONARY": ("P_v", "t", "Pim")}


def _value(d: dict, key: str, where: str) -> float:
    if key not in d:
        raise InputError(f"{where}: key {key!r} missing; add it")
    v = d[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise InputError(f"{where}: {key}: {v!r} is not a number; give a number")
    if not math.isfinite(v):
        raise InputError(f"{where}: {key}: value {v} is not finite; give a finite number")
    return float(v)


def _series(d: dict, key: str, where: str) -> np.ndarray:
    v = d.get(key)
    if not isinstance(v, list) or not v:
        raise InputError(f"{where}: {key}: expected a non-empty list of numbers")
    return np.array([_value({key: x}, key, f"{where}: {key}[{i}]") for i, x in enumerate(v)])


def _outlet_from_dict(cap: str, d: object, where: str, pu: float) -> OutletBC:
    """One outlet entry; resistances in pressure-unit s/mL, capacitances in mL/pressure-unit."""
    where = f"{where}: outlets: {cap}"
    if not isinstance(d, dict):
        raise InputError(f"{where}: expected a mapping with 'type' and its values")
    kind = str(d.get("type", "")).upper()
    if kind not in _FIELDS:
        raise InputError(f"{where}: type {d.get('type')!r} unknown; use RCR, RESISTANCE or CORONARY")
    unknown = set(d) - {"type", *_FIELDS[kind], *_OPTIONAL[kind]}
    if unknown:
        raise InputError(f"{where}: unknown key {sorted(unknown)[0]!r} for {kind}; "
                         f"allowed: {', '.join(_FIELDS[kind] + _OPTIONAL[kind])}")
    v = {k: _value(d, k, where) for k in _FIELDS[kind]}
    if kind == "RCR":
        return RCR(v["Rp"] * pu, v["C"] / pu, v["Rd"] * pu, _value(d, "Pd", where) * pu if "Pd" in d else 0.0)
    if kind == "RESISTANCE":
        return Resistance(v["R"] * pu, _value(d, "Pd", where) * pu if "Pd" in d else 0.0)
    t = _series(d, "t", where)
    pim = _series(d, "Pim", where)
    if len(t) != len(pim):
        raise InputError(f"{where}: t and Pim have different lengths ({len(t)}, {len(pim)}); make them equal")
    _waveform(t, pim, where)
    return Coronary(v["Ra1"] * pu, v["Ra2"] * pu, v["Ca"] / pu, v["Cc"] / pu, v["Rv1"] * pu,
                    _value(d, "P_v", where) * pu if "P_v" in d else 0.0, tuple(t), tuple(pim * pu))


def _load_mapping(path: Path) -> dict:
    suffix = path.suffix.lower()
    if suffix == ".json":
        data = read_json(path, "the boundary-condition file", "a rom2fmu BC file (docs/boundary-conditions.md)")
    elif suffix in (".yaml", ".yml"):
        import yaml

        if not path.is_file():
            raise InputError(f"{path}: file not found; check the path")
        try:
            data = yaml.safe_load(path.read_text())
        except yaml.YAMLError as err:
            mark = getattr(err, "problem_mark", None)
            at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
            raise InputError(f"{path}: invalid YAML{at}; fix the syntax there") from None
    else:
        raise InputError(f"{path}: unknown boundary-condition format {suffix!r}; use .json, .yaml or .yml")
    if not isinstance(data, dict):
        raise InputError(f"{path}: expected a mapping with 'inflow' and/or 'outlets' at the top")
    return data


def read_bc_file(path: str | os.PathLike[str]) -> BoundaryConditions:
    """Read rom2fmu's boundary-condition file (JSON or YAML; see docs/boundary-conditions.md)."""
    path = Path(path)
    data = _load_mapping(path)
    unknown = set(data) - {"pressure_unit", "inflow", "outlets"}
    if unknown:
        raise InputError(f"{path}: unknown top-level key {sorted(unknown)[0]!r}; "
                         "allowed: pressure_unit, inflow, outlets")
    unit = data.get("pressure_unit", "dyn/cm2")
    if unit not in _PRESSURE_UNITS:
        raise InputError(f"{path}: pressure_unit {unit!r} unknown; use 'dyn/cm2' or 'mmHg'")
    pu = _PRESSURE_UNITS[unit]
    bcs = BoundaryConditions()
    if "inflow" in data:
        bcs.set_inflow(_inflow_from_dict(data["inflow"], path))
    outlets = data.get("outlets", {})
    if not isinstance(outlets, dict):
        raise InputError(f"{path}: outlets: expected a mapping cap name -> condition")
    bcs.add_outlets({str(cap): _outlet_from_dict(str(cap), d, str(path), pu) for cap, d in outlets.items()},
                    str(path))
    return bcs


def _inflow_from_dict(d: object, path: Path) -> Inflow:
    where = f"{path}: inflow"
    if isinstance(d, (int, float)) and not isinstance(d, bool):
        d = {"Q": d}
    if not isinstance(d, dict):
        raise InputError(f"{where}: expected a number (constant mL/s) or a mapping with Q (and t) or file")
    unknown = set(d) - {"file", "t", "Q", "sign"}
    if unknown:
        raise InputError(f"{where}: unknown key {sorted(unknown)[0]!r}; allowed: file, t, Q, sign")
    sign = str(d.get("sign", "auto"))
    if "file" in d:
        if "t" in d or "Q" in d:
            raise InputError(f"{where}: give either 'file' or 'Q' (with 't'), not both")
        file = Path(str(d["file"]))
        return read_inflow(file if file.is_absolute() else path.parent / file, sign)
    if "Q" not in d:
        raise InputError(f"{where}: key 'Q' missing; give Q (a constant in mL/s, or a list with t) or file")
    if isinstance(d["Q"], list):
        t, q = _series(d, "t", where), _series(d, "Q", where)
        if len(t) != len(q):
            raise InputError(f"{where}: t and Q have different lengths ({len(t)}, {len(q)}); make them equal")
        return inflow_from_samples(t, q, where, sign)
    q0 = _value(d, "Q", where)
    return inflow_from_samples(np.array([0.0, 1.0]), np.array([q0, q0]), f"{where} (constant)", sign)


# --------------------------------------------------------------------------- defaults

@dataclass(frozen=True)
class OutletDefaults:
    """What ``--default-outlets`` assumes (all documented in docs/boundary-conditions.md).

    Attributes:
        kind: "RCR" or "RESISTANCE".
        mean_pressure_mmHg: target mean inlet pressure; the outlets' total resistance is this
            over the mean inflow.
        cardiac_output_l_min: mean inflow [L/min] of the default inflow waveform (used only
            when no inflow is given).
        murray_exponent: flow splits in proportion to r^m (Murray's law: m = 3).
        rp_fraction: Rp / (Rp + Rd) of each RCR.
        time_constant_s: Rd C of each RCR.
        period_s: period of the default inflow waveform.
    """

    kind: str = "RCR"
    mean_pressure_mmHg: float = 90.0
    cardiac_output_l_min: float = 5.0
    murray_exponent: float = 3.0
    rp_fraction: float = 0.09
    time_constant_s: float = 1.0
    period_s: float = 1.0


def default_inflow(defaults: OutletDefaults, n: int = 101) -> Inflow:
    """A pulsatile inflow with the default mean: a half sine over the first 35 % of the period
    (systole), zero in diastole, scaled to ``cardiac_output_l_min``."""
    t = np.linspace(0.0, defaults.period_s, n)
    ts = 0.35 * defaults.period_s
    shape = np.where(t < ts, np.sin(np.pi * np.minimum(t, ts) / ts), 0.0)
    mean = defaults.cardiac_output_l_min * 1000.0 / 60.0
    q = shape * mean / (np.trapezoid(shape, t) / defaults.period_s)
    return Inflow(t, q, f"default (half-sine systole, {defaults.cardiac_output_l_min:g} L/min, "
                        f"period {defaults.period_s:g} s)")


def default_outlets(cap_areas_cm2: dict[str, float], mean_flow_ml_s: float,
                    defaults: OutletDefaults, only: list[str] | None = None,
                    ) -> tuple[dict[str, OutletBC], str]:
    """Outlet conditions sized for a target mean pressure: the flow splits over all outlets
    by Murray's law (share proportional to r^m, r from the cap area), so outlet i gets the
    total resistance P_mean / (Q_mean share_i); RCRs with a fixed proximal fraction and time
    constant. ``only`` limits the result to those caps (the others keep the user's
    conditions). Returns the conditions and a sentence stating them.
    """
    if mean_flow_ml_s <= 0:
        raise InputError(f"inflow: mean flow {mean_flow_ml_s:g} mL/s is not positive, so default "
                         "outlets cannot be sized; give outlet conditions or a positive inflow")
    if defaults.kind not in ("RCR", "RESISTANCE"):
        raise InputError(f"--default-outlets: {defaults.kind!r} unknown; use RCR or RESISTANCE")
    caps = sorted(cap_areas_cm2)
    r = np.sqrt(np.array([cap_areas_cm2[c] for c in caps]) / np.pi)
    share = r**defaults.murray_exponent / np.sum(r**defaults.murray_exponent)
    p_mean = defaults.mean_pressure_mmHg * MMHG
    out: dict[str, OutletBC] = {}
    for cap, s in zip(caps, share):
        if only is not None and cap not in only:
            continue
        total = p_mean / (mean_flow_ml_s * s)
        if defaults.kind == "RESISTANCE":
            out[cap] = Resistance(total)
        else:
            rd = (1.0 - defaults.rp_fraction) * total
            out[cap] = RCR(defaults.rp_fraction * total, defaults.time_constant_s / rd, rd)
    text = (f"default outlets for {', '.join(out)}: {defaults.kind} sized for mean pressure "
            f"{defaults.mean_pressure_mmHg:g} mmHg at mean inflow {mean_flow_ml_s:.4g} mL/s, "
            f"flow split by Murray's law (r^{defaults.murray_exponent:g}: "
            + ", ".join(f"{c} {100 * s:.1f} %" for c, s in zip(caps, share)) + ")"
            + (f", Rp = {defaults.rp_fraction:g} of each outlet's resistance, Rd C = "
               f"{defaults.time_constant_s:g} s" if defaults.kind == "RCR" else ""))
    return out, text


def gather_conditions(*, bc_file: str | None = None, inflow: str | None = None,
                      rcrt: str | None = None, resistance: str | None = None,
                      coronary: str | None = None) -> BoundaryConditions:
    """Read every boundary-condition source the user named into one ``BoundaryConditions``."""
    bcs = read_bc_file(bc_file) if bc_file else BoundaryConditions()
    if inflow:
        bcs.set_inflow(read_inflow(inflow))
    for path, reader in ((rcrt, read_rcrt), (resistance, read_resistance), (coronary, read_coronary)):
        if path:
            bcs.add_outlets(reader(path), str(path))
    return bcs


def complete_conditions(bcs: BoundaryConditions, inlet: str, outlet_areas_cm2: dict[str, float],
                        defaults: OutletDefaults | None) -> BoundaryConditions:
    """Check ``bcs`` against the model's caps and, with ``defaults``, fill in what is missing.

    Without ``defaults`` a missing inflow or outlet condition is an ``InputError`` naming the
    cap. With them, a missing inflow becomes ``default_inflow`` and the outlets without a
    condition get ``default_outlets`` sized for the inflow's mean; each choice is added to
    ``bcs.notes``.
    """
    missing = bcs.check_caps(inlet, sorted(outlet_areas_cm2), allow_missing=defaults is not None)
    if bcs.inflow is None:
        if defaults is None:
            raise InputError(f"cap {inlet} (inlet): no inflow; give --inflow FILE, an 'inflow' in "
                             "--bc, or use --default-outlets")
        bcs.inflow = default_inflow(defaults)
        bcs.notes.append(f"inflow: none given; using the {bcs.inflow.source}")
    if missing:
        conditions, text = default_outlets(outlet_areas_cm2, bcs.inflow.mean_ml_s, defaults,
                                           only=missing)
        bcs.add_outlets(conditions, "default")
        bcs.notes.append(text)
    return bcs
