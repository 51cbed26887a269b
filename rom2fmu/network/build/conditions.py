"""Boundary conditions as plain data: the inflow and one condition per outlet cap.

CGS units (dyn/cm^2, mL/s, dyn s/cm^5, cm^5/dyn), keyed by cap name. The readers that make
them: ``simvascular`` (SimVascular's files) and ``bc_file`` (rom2fmu's JSON/YAML format);
``gather_conditions`` reads every source a user names; ``outlet_defaults`` fills the gaps.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field, fields
from typing import Union

import numpy as np

from rom2fmu.errors import InputError
from rom2fmu.network.names import unsafe_name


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

#: the values of each outlet type that must be positive (the others but pressures and times
#: must not be negative): a zero distal resistance of an RCR, or a zero coronary resistance,
#: leaves its capacitor without a discharge path.
_POSITIVE = {RCR: ("Rd",), Resistance: (), Coronary: ("Ra1", "Ra2", "Rv1")}
_SIGNED = ("Pd", "P_v", "t", "Pim")


def check_outlet(bc: OutletBC, where: str) -> OutletBC:
    """``bc`` if its values are physical; else an ``InputError`` naming ``where`` and the value.

    Resistances and capacitances must not be negative (those in ``_POSITIVE`` must be
    positive); every value, pressures included, must be finite.
    """
    for f in fields(bc):
        value = getattr(bc, f.name)
        if f.name in ("t", "Pim"):
            if not all(math.isfinite(x) for x in value):
                raise InputError(f"{where}: {f.name} holds a value that is not finite; give finite numbers")
            continue
        if not math.isfinite(value):
            raise InputError(f"{where}: {f.name} = {value} is not finite; give a finite number")
        if f.name in _SIGNED:
            continue
        if f.name in _POSITIVE[type(bc)] and value <= 0:
            raise InputError(f"{where}: {f.name} = {value:g} must be positive; give a positive value")
        if value < 0:
            raise InputError(f"{where}: {f.name} = {value:g} is negative; resistances and capacitances "
                             "are zero or positive")
    return bc


def finite_number(value: object, where: str, *, text: bool = False) -> float:
    """``value`` as a finite float: a JSON/YAML number, or with ``text`` a token of a text file.

    A boolean, a string (unless ``text``), a number too large for a float, NaN or infinity is
    an ``InputError`` naming ``where``.
    """
    if isinstance(value, bool) or not isinstance(value, (str, int, float)) or isinstance(value, str) != text:
        raise InputError(f"{where}: {value!r} is not a number; give a number")
    try:
        number = float(value)
    except ValueError:
        raise InputError(f"{where}: {value!r} is not a number; fix the value") from None
    except OverflowError:
        raise InputError(f"{where}: {value} is too large; give a finite number") from None
    if not math.isfinite(number):
        raise InputError(f"{where}: value {value} is not finite; give a finite number")
    return number


def check_waveform(t: np.ndarray, q: np.ndarray, where: str) -> None:
    """Samples of a periodic waveform: at least one, finite, times strictly increasing."""
    if len(t) < 1:
        raise InputError(f"{where}: no samples; give 't Q' lines")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(q))):
        raise InputError(f"{where}: a sample is not finite; give finite numbers")
    if len(t) > 1 and not np.all(np.diff(t) > 0):
        k = int(np.argmin(np.diff(t) > 0)) + 1
        raise InputError(f"{where}: time {t[k]} at sample {k + 1} does not increase; sort the samples by time")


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
            problem = unsafe_name(cap)
            if problem:
                raise InputError(f"{source}: cap {cap!r}: the name {problem}; cap names become CSV fields and "
                                 "file names: rename the face without commas, quotes, slashes or line breaks")
            if cap in self.outlets:
                raise InputError(f"{source}: cap {cap}: already has a condition from "
                                 f"{self.sources[cap]}; give each cap one condition")
            self.outlets[cap] = bc
            self.sources[cap] = source

    def set_inflow(self, inflow: Inflow) -> None:
        if self.inflow is not None:
            raise InputError(f"{inflow.source}: inflow already given by {self.inflow.source}; "
                             "give the inflow once (inflow= or the 'inflow' key of bc=)", option="inflow")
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
                                 "inflow; remove its outlet condition or name another inlet (inlet=)",
                                 option="inlet")
            if cap not in outlets:
                raise InputError(f"{self.sources[cap]}: cap {cap}: no such outlet in the model; "
                                 f"outlets are {', '.join(outlets)}")
        missing = [cap for cap in outlets if cap not in self.outlets]
        if missing and not allow_missing:
            raise InputError(
                f"cap {missing[0]}: no boundary condition"
                + (f" (nor for {', '.join(missing[1:])})" if len(missing) > 1 else "")
                + "; give one with bc=, rcrt=, resistance= or coronary=, or use default_outlets=",
                option="bc")
        return missing


PathLike = Union[str, os.PathLike]


def gather_conditions(*, bc: PathLike | None = None, inflow: PathLike | None = None,
                      rcrt: PathLike | None = None, resistance: PathLike | None = None,
                      coronary: PathLike | None = None, length_unit: str = "cm",
                      flow_unit: str | None = None) -> BoundaryConditions:
    """Read every boundary-condition source the user named into one ``BoundaryConditions``.

    ``bc`` is rom2fmu's JSON/YAML file (CGS or mmHg, whatever the model's unit);
    ``inflow``, ``rcrt``, ``resistance`` and ``coronary`` are SimVascular's files, in the
    model's unit system ``length_unit`` (flow in length^3/s unless ``flow_unit``), converted
    to CGS (see ``simvascular``).
    """
    # imported here: the readers build on the types above
    from rom2fmu.network.build import bc_file, simvascular  # noqa: PLC0415

    bcs = bc_file.read_bc_file(bc) if bc else BoundaryConditions()
    if inflow:
        bcs.set_inflow(simvascular.read_inflow(inflow, length_unit=length_unit, flow_unit=flow_unit))
    for path, reader in ((rcrt, simvascular.read_rcrt), (resistance, simvascular.read_resistance),
                         (coronary, simvascular.read_coronary)):
        if path:
            bcs.add_outlets(reader(path, length_unit=length_unit), str(path))
    return bcs
