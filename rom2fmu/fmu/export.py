"""Build a co-simulation FMU from a 0D network: ``build_fmu(network, "net.fmu")``.

The FMU's start values are real: the exporter runs the network's own steady initial state
(the inflow held at ``Q_init``, the mean of the source inflow) with rom2fmu's solver, so the
outputs' ``start`` (``initial="approx"``: they follow the parameters) are what the FMU reports
after initialisation with default parameters, and ``P_init`` / external outlet pressures start where the source network
settles.
"""
from __future__ import annotations

import os
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

from rom2fmu.atomic import atomic_path
from rom2fmu.errors import InputError
from rom2fmu.fmu.interface import FmuInterface, build_interface
from rom2fmu.fmu.packaging import BuiltFmu, write_fmu
from rom2fmu.network.model import Network
from rom2fmu.network.svzerod_json import network_to_dict
from rom2fmu.progress import Progress
from rom2fmu.solver.simulator import Simulator


def rom2fmu_version() -> str:
    try:
        return version("rom2fmu")
    except PackageNotFoundError:  # running from a source tree that was never installed
        return "unknown"


def _cap_values(sim: Simulator, names: list[str]) -> dict[str, tuple[float, float]]:
    out = {}
    for name in names:
        p_index, q_index = sim.bc_node(name)
        out[name] = (float(sim.y[p_index]), float(sim.y[q_index]))
    return out


def _steady_start_values(iface: FmuInterface, source_network: Network) -> float:
    """Fill in every start value from steady states of the network; returns the internal dt."""
    caps = [iface.inlet_bc] + iface.outlet_bcs
    source = Simulator(source_network, backend="numpy")  # what the FMU itself runs: no numba compile at export
    if not iface.inlet_pressure or source_network.boundary_condition(iface.inlet_bc).type == "FLOW":
        source.set_input(iface.inlet_bc, iface.mean_inflow)
    source.initialize(steady=True)
    steady = _cap_values(source, caps)
    for var in iface.variables:
        kind = var.binding[0]
        if kind in ("input", "initial_input") and var.unit == "dyn/cm2":
            var.start = steady[var.binding[1]][0]

    sim = Simulator(iface.network, backend="numpy")
    for var in iface.variables:
        if var.binding[0] == "parameter":
            sim.set_parameter(var.binding[1], var.binding[2], var.start)
    inputs = {v.binding[1]: v for v in iface.variables if v.binding[0] == "input"}
    initial = {v.binding[1]: v for v in iface.variables if v.binding[0] == "initial_input"}
    for bc in iface.input_bcs:
        sim.set_input(bc, (initial.get(bc) or inputs[bc]).start)
    sim.initialize()
    dt = float(sim.dt)
    now = _cap_values(sim, caps)
    for var in iface.variables:
        kind = var.binding[0]
        if kind == "output_pressure":
            var.start = now[var.binding[1]][0]
        elif kind == "output_flow":
            var.start = now[var.binding[1]][1]
        elif kind == "time_step":
            var.start = dt
    return dt


#: Masters such as fmpy double the default experiment's step until a run has at most this many.
MASTER_MAX_STEPS = 1000


def _default_experiment(network: Network, dt: float) -> dict[str, float]:
    """The source's cycles, as many as fit in MASTER_MAX_STEPS internal steps (at least one),
    at the internal step: a master's default step is then the one the model is accurate at."""
    params = network.simulation_parameters
    period = params.cardiac_period if params.cardiac_period and params.cardiac_period > 0 else None
    if period is None and params.number_of_time_pts_per_cardiac_cycle:
        period = dt * (params.number_of_time_pts_per_cardiac_cycle - 1)
    period = period or 1.0
    cycles = max(1, min(params.number_of_cardiac_cycles or 1, int(MASTER_MAX_STEPS * dt / period * (1 + 1e-9))))
    return {"startTime": 0.0, "stopTime": cycles * period, "stepSize": dt}


def build_fmu(network: Network, output: str | os.PathLike[str], *, source: str = "network",
              inlet_pressure: bool = False, outlets_external: bool = False, input_extrapolation: bool = True,
              with_loader: bool = True,
              model_name: str | None = None, progress: Progress | None = None) -> BuiltFmu:
    """Write ``network`` as an FMI 2.0 co-simulation FMU to ``output`` (atomically).

    ``source`` names the input (a surface or JSON file) in messages and in the FMU's
    description. ``inlet_pressure`` / ``outlets_external``: see ``rom2fmu.fmu.interface``.
    ``input_extrapolation`` (default): an input a master sets without derivatives is extrapolated
    over a step from its last two communication points; False holds it (the start value of the
    FMU's fixed parameter ``input_extrapolation``; docs/fmu.md).
    ``with_loader=False`` skips the C loader (Python hosts only, no input derivatives).
    """
    progress = progress or Progress.silent()
    output = Path(output)
    if output.suffix.lower() != ".fmu":
        raise InputError(f"{output}: output: an FMU file must end in .fmu; name it e.g. net.fmu")
    progress.stage("FMU interface and steady initial state")
    iface = build_interface(network, inlet_pressure=inlet_pressure, outlets_external=outlets_external,
                            input_extrapolation=input_extrapolation, source=source)
    dt = _steady_start_values(iface, network)
    ver = rom2fmu_version()
    name = model_name or output.stem
    description = (f"0D blood-flow network from {source}: {len(network.vessels)} vessels, inlet {iface.inlet_bc}, "
                   f"{len(iface.outlet_bcs)} outlets ({', '.join(iface.outlet_bcs[:8])}"
                   f"{', ...' if len(iface.outlet_bcs) > 8 else ''}); CGS units; generated by rom2fmu {ver}")
    progress.stage(f"writing {output}")
    with atomic_path(output) as tmp:
        built = write_fmu(tmp, iface, network_to_dict(iface.network), model_name=name, description=description,
                          version=ver, default_experiment=_default_experiment(network, dt), dt=dt,
                          with_loader=with_loader)
    progress.done()
    built.path = output
    return built
