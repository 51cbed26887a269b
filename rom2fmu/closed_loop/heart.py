"""The left heart of rom2fmu's closed loops, as a network of svZeroDSolver's own blocks.

    VENOUS (PRESSURE, P_venous) -> heart_vein -> mitral (ValveTanh) -> LV (ChamberElastanceInductor,
    half-cosine activation) -> aortic (ValveTanh) -> heart_root (BloodVesselCRL: C, R, L) -> ao (the port)

``heart_network(p)`` is the heart alone, its aortic end ``ao`` a PRESSURE condition held at
``P_ao_initial`` (the port a heart FMU's input ``P_ao`` drives, ``rom2fmu.fmu.heart``);
``rom2fmu.closed_loop.compose`` joins it to an arterial network.

Defaults give a resting adult left heart: 75 beats/min, into a typical systemic load (the
outlet FMU's default RCR: Rp 0.05 mmHg s/mL, C 1.6 mL/mmHg, Rd 1.05 mmHg s/mL) a cardiac output
of about 5 L/min and an aortic pressure of about 120/70 mmHg (measured in
tests/test_closed_loop.py). The aortic root is a BloodVesselCRL with no inertance: its
resistance (the aorta's characteristic impedance) sits between the port and its capacitance,
so the port's flow depends on its pressure through a resistance; a capacitance or an LC pair
at the port makes Gauss-Seidel coupling at 1 ms unstable (seen while building this). CGS units.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields

from rom2fmu.errors import InputError
from rom2fmu.network.model import BoundaryCondition, Chamber, Network, SimulationParameters, Valve, Vessel
from rom2fmu.physics import MMHG

#: block names of the heart network
VENOUS, VEIN, MITRAL, LV, AORTIC, ROOT, AORTA = "VENOUS", "heart_vein", "mitral", "LV", "aortic", "heart_root", "ao"


@dataclass
class HeartParameters:
    """The heart's values, CGS (pressure dyn/cm2, volume mL, time s)."""

    period: float = 0.8  #: s (75 beats/min)
    t_active: float = 0.0  #: s, start of ventricular contraction in the cycle
    t_twitch: float = 0.4  #: s, duration of the contraction (half-cosine activation)
    Emax: float = 2.2 * MMHG  #: dyn/cm2/mL, end-systolic elastance
    Emin: float = 0.055 * MMHG  #: dyn/cm2/mL, diastolic elastance
    Vrd: float = 10.0  #: mL, diastolic rest volume
    Vrs: float = 5.0  #: mL, systolic rest volume
    Impedance: float = 0.0  #: dyn s2/cm5, chamber outflow inertance (the root carries it)
    P_venous: float = 6.6 * MMHG  #: dyn/cm2, pulmonary venous (filling) pressure
    R_vein: float = 0.003 * MMHG  #: dyn s/cm5, venous / atrial resistance
    mitral_Rmin: float = 0.004 * MMHG  #: dyn s/cm5, open mitral valve
    aortic_Rmin: float = 0.004 * MMHG  #: dyn s/cm5, open aortic valve
    Rmax: float = 100.0 * MMHG  #: dyn s/cm5, closed valves
    steepness: float = 0.01  #: 1/(dyn/cm2), ValveTanh switch steepness
    R_root: float = 0.04 * MMHG  #: dyn s/cm5, aortic root resistance (about the aorta's characteristic impedance)
    L_root: float = 0.0  #: dyn s2/cm5, aortic root inertance (none: see the module docstring)
    C_root: float = 0.35 / MMHG  #: cm5/dyn, aortic root compliance (at the valve side; the proximal aorta's)
    V_initial: float = 120.0  #: mL, ventricular volume at t = 0 (end diastole)
    P_ao_initial: float = 80.0 * MMHG  #: dyn/cm2, aortic pressure the heart starts with
    points_per_cycle: int = 801  #: internal time steps per cycle + 1 (1 ms at 0.8 s)

    def check(self, source: str = "heart parameters") -> None:
        """InputError naming the first value that is not finite, not positive, or a contraction
        longer than the period."""
        for f in fields(self):
            value = getattr(self, f.name)
            if not math.isfinite(value):
                raise InputError(f"{source}: {f.name}: {value} is not a finite number; give a number")
            if f.name not in ("t_active", "Impedance", "L_root") and value <= 0.0:
                raise InputError(f"{source}: {f.name}: {value} must be > 0; give a positive value")
        if self.t_active + self.t_twitch > self.period:
            raise InputError(f"{source}: t_twitch: contraction {self.t_active} + {self.t_twitch} s is longer "
                             f"than the period {self.period} s; shorten it or lengthen the period")


#: heart FMU parameter name -> (block, key, description): the values a master may tune
TUNABLE = {
    "LV.Emax": (LV, "Emax", "end-systolic elastance of the ventricle [dyn/cm2/mL]"),
    "LV.Emin": (LV, "Emin", "diastolic elastance of the ventricle [dyn/cm2/mL]"),
    "LV.Vrd": (LV, "Vrd", "diastolic rest volume of the ventricle [mL]"),
    "LV.Vrs": (LV, "Vrs", "systolic rest volume of the ventricle [mL]"),
    "LV.Impedance": (LV, "Impedance", "outflow inertance of the ventricle"),
    "mitral.Rmin": (MITRAL, "Rmin", "resistance of the open mitral valve"),
    "mitral.Rmax": (MITRAL, "Rmax", "resistance of the closed mitral valve"),
    "aortic.Rmin": (AORTIC, "Rmin", "resistance of the open aortic valve"),
    "aortic.Rmax": (AORTIC, "Rmax", "resistance of the closed aortic valve"),
    "root.R": (ROOT, "R_poiseuille", "aortic root resistance"),
    "root.L": (ROOT, "L", "aortic root inertance"),
    "root.C": (ROOT, "C", "aortic root compliance"),
    "P_venous": (VENOUS, "P", "pulmonary venous (filling) pressure"),
}


def _constant(key: str, value: float, period: float) -> dict[str, list[float]]:
    """A constant PRESSURE table as svZeroDSolver wants it: two samples over the period."""
    return {key: [value, value], "t": [0.0, period]}


def heart_network(p: HeartParameters | None = None) -> Network:
    """The heart alone, its aortic end ``ao`` held at ``P_ao_initial``."""
    p = p or HeartParameters()
    p.check()
    valve = {"Rmax": p.Rmax, "Steepness": p.steepness}
    # residuals here are pressures of 1e5 dyn/cm2 and a closed valve's 1e5 resistance: Newton
    # stalls near 1e-8 (the reference's default), so stop at 1e-6 dyn/cm2 (1e-9 mmHg)
    simulation = SimulationParameters(number_of_cardiac_cycles=10, number_of_time_pts_per_cardiac_cycle=int(
        p.points_per_cycle), cardiac_period=p.period, steady_initial=False, absolute_tolerance=1e-6)
    return Network(
        simulation_parameters=simulation,
        boundary_conditions=[BoundaryCondition(VENOUS, "PRESSURE", _constant("P", p.P_venous, p.period)),
                             BoundaryCondition(AORTA, "PRESSURE", _constant("P", p.P_ao_initial, p.period))],
        # BloodVesselCRL: the capacitance at the valve side, the port behind R (and L)
        vessels=[Vessel(0, VEIN, "BloodVesselCRL", {"R_poiseuille": p.R_vein}, inlet_bc=VENOUS, length=1.0),
                 Vessel(1, ROOT, "BloodVesselCRL", {"R_poiseuille": p.R_root, "L": p.L_root, "C": p.C_root},
                        outlet_bc=AORTA, length=1.0)],
        valves=[Valve(MITRAL, "ValveTanh", {**valve, "Rmin": p.mitral_Rmin}, VEIN, LV),
                Valve(AORTIC, "ValveTanh", {**valve, "Rmin": p.aortic_Rmin}, LV, ROOT)],
        chambers=[Chamber(LV, "ChamberElastanceInductor",
                          {"Emax": p.Emax, "Emin": p.Emin, "Vrd": p.Vrd, "Vrs": p.Vrs, "Impedance": p.Impedance},
                          {"type": "half_cosine", "t_active": p.t_active, "t_twitch": p.t_twitch})],
        initial_condition=_initial_state(p))


def _initial_state(p: HeartParameters) -> dict[str, float]:
    """A consistent start at rest (A = 0, valves shut, no flow): the venous side at P_venous,
    the ventricle at Emin (V_initial - Vrd), the root at P_ao_initial. A start with the root
    empty against an aortic pressure makes the first steps a violent transient."""
    p_lv = p.Emin * (p.V_initial - p.Vrd)
    nodes = {(VENOUS, VEIN): p.P_venous, (VEIN, MITRAL): p.P_venous, (MITRAL, LV): p_lv, (LV, AORTIC): p_lv,
             (AORTIC, ROOT): p.P_ao_initial, (ROOT, AORTA): p.P_ao_initial}
    state = {f"pressure:{a}:{b}": value for (a, b), value in nodes.items()}
    state[f"Vc:{LV}"] = p.V_initial
    return state
