"""The blocks of a network and the connections between them, in svZeroDSolver's order.

Every connection ``(upstream, downstream)`` becomes one node with a flow and a pressure
unknown named ``flow:<upstream>:<downstream>`` / ``pressure:<upstream>:<downstream>``.
The order of blocks and connections here fixes the order of the unknowns, which the
variable-based output follows, so it mirrors the reference reader exactly.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ..errors import InputError
from .model import Network

HEART_NAME = "CLH"
HEART_INLET = "J_heart_inlet"
HEART_OUTLET = "J_heart_outlet"


@dataclass(frozen=True)
class BlockSpec:
    """One block of the network as the solver sees it.

    ``category`` is one of vessel, coupling, bc, junction, heart, valve, chamber; ``values``
    are the block's validated input values (junction values for junctions, parameters for
    the heart, ...); ``activation`` a chamber's activation function; ``periodic`` is False
    only for non-periodic coupling blocks.
    """

    name: str
    type: str
    category: str
    values: dict[str, Any]
    activation: dict[str, Any] | None = None
    periodic: bool = True


def blocks(network: Network) -> list[BlockSpec]:
    """All blocks, in the reference's creation order."""
    out = [BlockSpec(v.name, v.type, "vessel", v.values) for v in network.vessels]
    out += [BlockSpec(c.name, c.type, "coupling", c.values, periodic=c.periodic) for c in network.coupling_blocks]
    out += [BlockSpec(b.name, b.type, "bc", b.values) for b in network.boundary_conditions]
    out += [BlockSpec(j.name, j.type, "junction", j.values) for j in network.junctions]
    if network.closed_loop_heart is not None:
        out.append(BlockSpec(HEART_NAME, network.closed_loop_heart.type, "heart", network.closed_loop_heart.parameters))
        out.append(BlockSpec(HEART_INLET, "NORMAL_JUNCTION", "junction", {}))
        out.append(BlockSpec(HEART_OUTLET, "NORMAL_JUNCTION", "junction", {}))
    out += [BlockSpec(v.name, v.type, "valve", v.values) for v in network.valves]
    out += [BlockSpec(c.name, c.type, "chamber", c.values, activation=c.activation) for c in network.chambers]
    return out


def closed_loop_bcs(network: Network) -> list[str]:
    """Boundary conditions that drain into the heart's inlet junction."""
    names = []
    for bc in network.boundary_conditions:
        if bc.type == "ClosedLoopRCR":
            if bc.values.get("closed_loop_outlet", False):
                names.append(bc.name)
        elif bc.type in ("ClosedLoopCoronaryLeft", "ClosedLoopCoronaryRight"):
            names.append(bc.name)
    return names


def connections(network: Network) -> list[tuple[str, str]]:
    """Every ``(upstream, downstream)`` block pair, in the reference's node order."""
    out: list[tuple[str, str]] = []
    for v in network.vessels:
        if v.inlet_bc is not None:
            out.append((v.inlet_bc, v.name))
        if v.outlet_bc is not None:
            out.append((v.name, v.outlet_bc))
    vessel_names = {v.name for v in network.vessels}
    bc_types = {b.name: b.type for b in network.boundary_conditions}
    for c in network.coupling_blocks:
        if c.location == "inlet":
            out.append((c.name, c.connected_block))
        elif bc_types.get(c.connected_block) == "ClosedLoopRCR" or c.connected_block in vessel_names:
            out.append((c.connected_block, c.name))
    for j in network.junctions:
        out += [(name, j.name) for name in j.inlets]
        out += [(j.name, name) for name in j.outlets]
    if network.closed_loop_heart is not None:
        out.append((HEART_INLET, HEART_NAME))
        out += [(name, HEART_INLET) for name in closed_loop_bcs(network)]
        out.append((HEART_NAME, HEART_OUTLET))
        out += [(HEART_OUTLET, name) for name in network.closed_loop_heart.outlet_blocks]
    for v in network.valves:
        out.append((v.upstream, v.name))
        out.append((v.name, v.downstream))
    return out


#: (inlet count, outlet count) each block category needs; None = one or more.
_PORTS = {
    "vessel": (1, 1), "junction": (None, None), "heart": (1, 1), "valve": (1, 1), "chamber": (1, 1),
}


def check_topology(network: Network, source: str = "<network>") -> None:
    """Raise an ``InputError`` for unknown names, disconnected or doubly driven blocks."""
    specs = blocks(network)
    seen: dict[str, str] = {}
    for spec in specs:
        if spec.name in seen:
            raise InputError(f"{source}: block name '{spec.name}' is used twice ({seen[spec.name]} and "
                             f"{spec.category}); names must be unique")
        seen[spec.name] = spec.category
    for j in network.junctions:
        for side, names in (("inlet", j.inlets), ("outlet", j.outlets)):
            twice = sorted({n for n in names if names.count(n) > 1})
            if twice:
                raise InputError(f"{source}: junction '{j.name}' lists '{twice[0]}' twice among its {side}s; "
                                 "list each block once")
        both = sorted(set(j.inlets) & set(j.outlets))
        if both:
            raise InputError(f"{source}: junction '{j.name}' has '{both[0]}' as inlet and outlet (a loop onto "
                             "itself); connect the block's outlet to a different junction than its inlet")
    conns = connections(network)
    n_in = {s.name: 0 for s in specs}
    n_out = {s.name: 0 for s in specs}
    for up, down in conns:
        for name, role in ((up, "upstream"), (down, "downstream")):
            if name not in n_in:
                raise InputError(
                    f"{source}: a connection {up} -> {down} names '{name}' ({role}), which is no block of the network; "
                    "check the spelling of the boundary condition, vessel or block name"
                )
        n_out[up] += 1
        n_in[down] += 1
    heart_bcs = set(closed_loop_bcs(network))
    for spec in specs:
        if spec.category in ("bc", "coupling"):
            if spec.name in heart_bcs:
                if network.closed_loop_heart is None:
                    raise InputError(f"{source}: boundary condition '{spec.name}' ({spec.type}) drains into a heart, "
                                     "but the network has no ClosedLoopHeartAndPulmonary block")
                want = (1, 1)
            else:
                total = n_in[spec.name] + n_out[spec.name]
                if total != 1:
                    state = "not connected" if total == 0 else f"connected {total} times"
                    raise InputError(f"{source}: {spec.category} '{spec.name}' is {state}; "
                                     "a boundary condition attaches to exactly one vessel end")
                continue
        else:
            want = _PORTS[spec.category]
        for count, need, side in ((n_in[spec.name], want[0], "inlet"), (n_out[spec.name], want[1], "outlet")):
            if need is None and count == 0 or need is not None and count < need:
                raise InputError(f"{source}: {spec.category} '{spec.name}' has no {side} connection (a disconnected node); "
                                 f"attach a boundary condition or a junction to its {side}")
            if need is not None and count > need:
                raise InputError(f"{source}: {spec.category} '{spec.name}' has {count} {side} connections (a doubly driven "
                                 f"node); connect its {side} to exactly one block, through a junction if several")
    _check_components(specs, conns, source)


def _check_components(specs: list[BlockSpec], conns: list[tuple[str, str]], source: str) -> None:
    """Every connected part of the network needs a boundary condition, a coupling block or a
    heart to set its pressure and flow: a loop of vessels and junctions alone has no solution."""
    parent = {s.name: s.name for s in specs}

    def root(name: str) -> str:
        while parent[name] != name:
            parent[name] = parent[parent[name]]
            name = parent[name]
        return name

    for up, down in conns:
        parent[root(up)] = root(down)
    anchored = {root(s.name) for s in specs if s.category in ("bc", "coupling", "heart", "chamber")}
    for spec in specs:
        if root(spec.name) not in anchored:
            raise InputError(f"{source}: {spec.category} '{spec.name}' belongs to a part of the network with no "
                             "boundary condition (a closed loop or an island); connect that part to the rest or "
                             "give it an inflow and an outlet condition")
