"""Every element kind, and the registry that maps svZeroDSolver type names to them.

Adding an element: write its ``Block`` subclass and list it in ``_KINDS`` (and its
parameters in ``rom2fmu.network.schema``).
"""
from __future__ import annotations

from ..block import Block
from .boundary import RCR, ClosedLoopRCR, FlowBC, PressureBC, ResistanceBC
from .chambers import ChamberElastanceInductor, ChamberElastanceInductorExponential, LinearElastanceChamber
from .coronary import ClosedLoopCoronary, Coronary, CoronaryVarRes
from .heart import ClosedLoopHeart
from .junctions import BloodVesselJunction, NormalJunction, ResistiveJunction
from .valves import PiecewiseValve, ValveTanh
from .vessels import BloodVessel, BloodVesselCRL, BloodVesselRC, ChamberSphere

_KINDS: tuple[type[Block], ...] = (
    BloodVessel, BloodVesselCRL, BloodVesselRC, ChamberSphere,
    NormalJunction, BloodVesselJunction, ResistiveJunction,
    FlowBC, PressureBC, ResistanceBC, RCR, ClosedLoopRCR,
    Coronary, CoronaryVarRes, ClosedLoopCoronary,
    ClosedLoopHeart,
    ValveTanh, PiecewiseValve,
    ChamberElastanceInductor, ChamberElastanceInductorExponential, LinearElastanceChamber,
)

REGISTRY: dict[str, type[Block]] = {name: kind for kind in _KINDS for name in kind.types}
