"""The 0D network as plain data: the sections of an svZeroDSolver JSON file.

Units are whatever the network uses consistently (SimVascular: CGS, pressure dyn/cm^2,
flow mL/s, R dyn s/cm^5, C cm^5/dyn, L g/cm^4). A time-dependent value is a list with a
matching ``t`` list in the same ``values`` dict; a constant is a number (or a 1-list).
Connections are by block name; ``rom2fmu.network.svzerod_json`` reads and writes the file.
This module needs nothing but the standard library: it travels inside every FMU.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any


@dataclass
class Vessel:
    """A vessel segment (``vessels`` entry).

    ``type`` is the ``zero_d_element_type`` (BloodVessel, BloodVesselCRL, BloodVesselRC,
    ChamberSphere); ``values`` its ``zero_d_element_values``; ``inlet_bc`` / ``outlet_bc``
    name boundary conditions attached to its ends. ``length`` is informative only.
    """

    id: int
    name: str
    type: str
    values: dict[str, Any]
    inlet_bc: str | None = None
    outlet_bc: str | None = None
    length: float | None = None


@dataclass
class Junction:
    """A junction joining the outlets of ``inlets`` to the inlets of ``outlets`` (block names).

    ``by_vessel_ids`` records whether the file named vessels by id (``inlet_vessels``) or
    blocks by name (``inlet_blocks``), so that writing it back keeps the user's style.
    """

    name: str
    type: str
    inlets: list[str]
    outlets: list[str]
    values: dict[str, Any] = field(default_factory=dict)
    by_vessel_ids: bool = True


@dataclass
class BoundaryCondition:
    """A boundary condition block (FLOW, PRESSURE, RESISTANCE, RCR, CORONARY, ...)."""

    name: str
    type: str
    values: dict[str, Any]


@dataclass
class Chamber:
    """A heart chamber block; ``activation`` is its ``activation_function`` dict, if any."""

    name: str
    type: str
    values: dict[str, Any]
    activation: dict[str, Any] | None = None


@dataclass
class Valve:
    """A valve between ``upstream`` and ``downstream`` blocks; ``values`` are its other params."""

    name: str
    type: str
    values: dict[str, Any]
    upstream: str
    downstream: str


@dataclass
class ClosedLoopHeart:
    """The ``ClosedLoopHeartAndPulmonary`` block (always named ``CLH`` by the solver)."""

    cardiac_cycle_period: float
    outlet_blocks: list[str]
    parameters: dict[str, Any]
    type: str = "ClosedLoopHeartAndPulmonary"


@dataclass
class CouplingBlock:
    """An ``external_solver_coupling_blocks`` entry: a FLOW or PRESSURE port to an external solver."""

    name: str
    type: str
    location: str
    connected_block: str
    values: dict[str, Any]
    periodic: bool = True


@dataclass
class SimulationParameters:
    """``simulation_parameters``; defaults are svZeroDSolver's.

    ``number_of_cardiac_cycles`` and ``number_of_time_pts_per_cardiac_cycle`` are required
    unless ``coupled_simulation``. ``extra`` keeps keys the solver does not use (for example
    ``density``, ``viscosity``, ``model_name`` written by the builders).
    """

    number_of_cardiac_cycles: int | None = None
    number_of_time_pts_per_cardiac_cycle: int | None = None
    cardiac_period: float | None = None
    absolute_tolerance: float = 1e-8
    maximum_nonlinear_iterations: int = 30
    rho_infty: float = 0.5
    steady_initial: bool = True
    output_variable_based: bool = False
    output_all_cycles: bool = False
    output_mean_only: bool = False
    output_derivative: bool = False
    output_interval: int = 1
    use_cycle_to_cycle_error: bool = False
    sim_cycle_to_cycle_percent_error: float = 1.0
    coupled_simulation: bool = False
    number_of_time_pts: int | None = None
    external_step_size: float = 0.1
    extra: dict[str, Any] = field(default_factory=dict)


@dataclass
class Network:
    """A whole 0D network: every section of an svZeroDSolver input file.

    ``extra`` keeps top-level keys the solver ignores (``description``, ``_rom2fmu_caps``...),
    so that reading and writing a file loses nothing.
    """

    simulation_parameters: SimulationParameters
    boundary_conditions: list[BoundaryCondition]
    vessels: list[Vessel] = field(default_factory=list)
    junctions: list[Junction] = field(default_factory=list)
    chambers: list[Chamber] = field(default_factory=list)
    valves: list[Valve] = field(default_factory=list)
    closed_loop_heart: ClosedLoopHeart | None = None
    coupling_blocks: list[CouplingBlock] = field(default_factory=list)
    initial_condition: dict[str, float] = field(default_factory=dict)
    initial_condition_d: dict[str, float] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)

    def to_json(self, path: str | os.PathLike[str]) -> None:
        """Write the network as svZeroDSolver JSON, atomically (``rom2fmu.load_network`` reads it back)."""
        from .svzerod_json import save_network  # noqa: PLC0415 - the reader/writer imports this module

        save_network(self, path)

    def boundary_condition(self, name: str) -> BoundaryCondition:
        """The boundary condition called ``name`` (KeyError if there is none)."""
        for bc in self.boundary_conditions:
            if bc.name == name:
                return bc
        raise KeyError(name)

    def vessel(self, name: str) -> Vessel:
        """The vessel called ``name`` (KeyError if there is none)."""
        for vessel in self.vessels:
            if vessel.name == name:
                return vessel
        raise KeyError(name)
