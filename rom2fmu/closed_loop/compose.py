"""Networks made of networks: a heart and an arterial network (and outlet models) as ONE network.

Everything here works on the ``Network`` data model (``rom2fmu.network.model``):

- ``prefixed(network, prefix)``: every block renamed ``<prefix><name>`` (an outlet model's blocks
  ``RCR_1.outlet``, ``RCR_1.RCR``), so parts with the same block names can share a network;
- ``join(base, part, at=..., port=..., junction=...)``: the part's boundary condition ``port``
  and the base's ``at`` are replaced by a junction between the vessels they ended; the coupling
  ``Q -> Q``, ``P -> P`` a co-simulation imposes across that port, solved at once;
- ``closed_loop_network(arterial, heart)``: the heart's port ``ao`` joined to the arterial
  inlet (the monolithic reference of a heart + network co-simulation); ``with_outlets``: outlet
  models (an outlet FMU's network) in place of outlet conditions;
- ``initialized_state(network, inputs)`` / ``renamed_unknowns``: a part's state after an FMU's
  initialisation, named as the joined network names its unknowns; ``cosimulation_start`` is
  that state for a heart and a network FMU, the start that makes the monolithic model start
  where the co-simulation does.

Unknowns are named as svZeroDSolver names them: ``<kind>:<block>`` or ``<kind>:<upstream>:<downstream>``.
"""
from __future__ import annotations

import copy
from dataclasses import replace

from rom2fmu.closed_loop.heart import AORTA, HeartParameters, heart_network
from rom2fmu.errors import InputError
from rom2fmu.fmu.interface import build_interface
from rom2fmu.network.model import Junction, Network
from rom2fmu.solver.simulator import Simulator

#: the junction between the heart's root and the arterial inlet vessel
HEART_JUNCTION = "J_heart_aorta"


def block_names(network: Network) -> list[str]:
    """Every named block: boundary conditions, vessels, junctions, chambers, valves."""
    return ([bc.name for bc in network.boundary_conditions] + [v.name for v in network.vessels]
            + [j.name for j in network.junctions] + [c.name for c in network.chambers]
            + [v.name for v in network.valves])


def renamed_unknowns(values: dict[str, float], names: dict[str, str]) -> dict[str, float]:
    """``values`` keyed by unknown names with every block in ``names`` (old -> new) renamed."""
    out = {}
    for key, value in values.items():
        kind, *blocks = key.split(":")
        out[":".join([kind] + [names.get(b, b) for b in blocks])] = value
    return out


def prefixed(network: Network, prefix: str) -> Network:
    """A copy of ``network`` with every block (and the unknowns of its initial condition) renamed
    ``<prefix><name>``."""
    names = {n: prefix + n for n in block_names(network)}
    net = copy.deepcopy(network)
    for bc in net.boundary_conditions:
        bc.name = names[bc.name]
    for v in net.vessels:
        v.name = names[v.name]
        v.inlet_bc = v.inlet_bc and names[v.inlet_bc]
        v.outlet_bc = v.outlet_bc and names[v.outlet_bc]
    for j in net.junctions:
        j.name, j.inlets, j.outlets = names[j.name], [names[n] for n in j.inlets], [names[n] for n in j.outlets]
    for c in net.chambers:
        c.name = names[c.name]
    for v in net.valves:
        v.name, v.upstream, v.downstream = names[v.name], names[v.upstream], names[v.downstream]
    net.initial_condition = renamed_unknowns(net.initial_condition, names)
    net.initial_condition_d = renamed_unknowns(net.initial_condition_d, names)
    return net


def port_vessel(network: Network, bc: str, source: str = "network") -> tuple[str, bool]:
    """(the vessel boundary condition ``bc`` sits on, whether it is that vessel's inlet)."""
    ends = [(v.name, True) for v in network.vessels if v.inlet_bc == bc]
    ends += [(v.name, False) for v in network.vessels if v.outlet_bc == bc]
    if len(ends) != 1:
        raise InputError(f"{source}: boundary condition {bc}: the port must sit on exactly one vessel end "
                         f"(found {len(ends)}); name the inlet or outlet condition of one vessel")
    return ends[0]


def join(base: Network, part: Network, *, at: str, port: str, junction: str,
         source: str = "closed loop") -> Network:
    """``base`` and ``part`` as one network, joined through a NORMAL_JUNCTION ``junction``.

    ``at`` is a boundary condition of the base, ``port`` one of the part, at opposite ends of
    vessels (an inlet and an outlet); both are dropped and the junction joins the vessel that
    ended upstream to the one that began downstream. The upstream side's simulation parameters
    (a heart's period and time step) are the network's; base blocks come first and keep their
    vessel ids, the part's follow. Unknowns of the initial conditions that named a dropped
    condition name the junction.
    """
    base_vessel, at_inlet = port_vessel(base, at, source)
    part_vessel, port_inlet = port_vessel(part, port, source)
    if at_inlet == port_inlet:
        end = "inlet" if at_inlet else "outlet"
        raise InputError(f"{source}: {at} and {port} are both vessel {end}s; join an outlet to an inlet")
    clash = (set(block_names(base)) - {at}) & (set(block_names(part)) - {port}) | {junction} & set(
        block_names(base) + block_names(part))
    if clash:
        raise InputError(f"{source}: blocks {', '.join(sorted(clash))} are in both parts; "
                         f"rename them (e.g. rom2fmu.closed_loop.compose.prefixed)")
    base, part = copy.deepcopy(base), copy.deepcopy(part)
    first_id = max((v.id for v in base.vessels), default=-1) + 1
    part.vessels = [replace(v, id=first_id + k) for k, v in enumerate(part.vessels)]
    for net, bc in ((base, at), (part, port)):
        for v in net.vessels:
            v.inlet_bc, v.outlet_bc = (None if v.inlet_bc == bc else v.inlet_bc), (None if v.outlet_bc == bc else v.outlet_bc)
        net.boundary_conditions = [c for c in net.boundary_conditions if c.name != bc]
    upstream, downstream = (part, base) if at_inlet else (base, part)
    inlets, outlets = ([part_vessel], [base_vessel]) if at_inlet else ([base_vessel], [part_vessel])
    names = {at: junction, port: junction}
    return Network(
        simulation_parameters=copy.deepcopy(upstream.simulation_parameters),
        boundary_conditions=upstream.boundary_conditions + downstream.boundary_conditions,
        vessels=base.vessels + part.vessels,
        junctions=base.junctions + part.junctions + [Junction(junction, "NORMAL_JUNCTION", inlets, outlets)],
        chambers=base.chambers + part.chambers, valves=base.valves + part.valves,
        initial_condition=renamed_unknowns({**base.initial_condition, **part.initial_condition}, names),
        initial_condition_d=renamed_unknowns({**base.initial_condition_d, **part.initial_condition_d}, names),
        extra=base.extra)


def inlet_condition(network: Network, source: str = "arterial network") -> str:
    """The one boundary condition at a vessel inlet (the port a heart drives)."""
    inlets = [v.inlet_bc for v in network.vessels if v.inlet_bc]
    if len(inlets) != 1:
        raise InputError(f"{source}: vessels: the heart needs exactly one inlet vessel (found {len(inlets)}); "
                         f"give the network one inlet condition")
    return inlets[0]


def _heart(heart: HeartParameters | Network | None) -> Network:
    return heart if isinstance(heart, Network) else heart_network(heart)


def closed_loop_network(arterial: Network, heart: HeartParameters | Network | None = None, *,
                        initial_condition: dict[str, float] | None = None) -> Network:
    """The heart and an arterial network as ONE network (the monolithic reference of a co-simulation).

    ``heart``: its parameters (default ``HeartParameters()``) or its network (a heart FMU's,
    port ``ao``). The heart's root joins the arterial network's inlet vessel through the
    junction ``J_heart_aorta`` (equal pressure, equal flow: what the coupling ``Q_ao -> Q_in``,
    ``P_in -> P_ao`` imposes); the arterial inlet condition is dropped. The time step and
    period are the heart's. ``initial_condition`` (unknown name -> value) overrides the start,
    e.g. with ``cosimulation_start``.
    """
    net = join(arterial, _heart(heart), at=inlet_condition(arterial), port=AORTA, junction=HEART_JUNCTION,
               source="closed loop (heart + arterial network)")
    net.initial_condition.update(initial_condition or {})
    return net


def with_outlets(arterial: Network, outlets: dict[str, Network]) -> Network:
    """``arterial`` with each outlet condition ``bc`` of ``outlets`` (bc name -> outlet model, a
    network with one inlet condition) replaced by that model: its blocks renamed ``<bc>.<name>``,
    its inlet joined to the outlet vessel through the junction ``J_<bc>``."""
    net = arterial
    for bc, outlet in outlets.items():
        part = prefixed(outlet, f"{bc}.")
        net = join(net, part, at=bc, port=inlet_condition(part, f"outlet model for {bc}"), junction=f"J_{bc}",
                   source=f"arterial network + outlet model {bc}")
    return net


def initialized_state(network: Network, inputs: dict[str, float] | None = None) -> dict[str, float]:
    """Every unknown of ``network`` after initialisation with its FLOW/PRESSURE conditions
    ``inputs`` (name -> value) held: what an FMU of it holds after fmi2ExitInitializationMode."""
    sim = Simulator(network, backend="numpy")  # the start of an FMU, which runs numpy
    for bc, value in (inputs or {}).items():
        sim.set_input(bc, value)
    sim.initialize()
    return {name: float(sim.y[k]) for k, name in enumerate(sim.variable_names)}


def cosimulation_start(arterial: Network, heart: HeartParameters | Network | None = None) -> dict[str, float]:
    """The state a heart FMU and a network FMU of ``arterial`` are in after initialisation, named
    as ``closed_loop_network`` names the unknowns: give it as its ``initial_condition`` and the
    monolithic model starts where the co-simulation does (the network at its steady state for
    the mean inflow, the heart at rest with its aorta at the port's pressure, ``P_ao_initial``)."""
    heart = _heart(heart)
    iface = build_interface(arterial)
    net = initialized_state(iface.network, {iface.inlet_bc: iface.mean_inflow})
    p_ao = heart.boundary_condition(AORTA).values["P"]
    heart_start = initialized_state(heart, {AORTA: float(p_ao[0] if isinstance(p_ao, list) else p_ao)})
    return {**renamed_unknowns(net, {iface.inlet_bc: HEART_JUNCTION}),
            **renamed_unknowns(heart_start, {AORTA: HEART_JUNCTION})}
