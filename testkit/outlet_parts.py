"""A network FMU with external outlets and an RCR outlet FMU of each of its own RCRs: the parts
of a loop whose outlets are closed by other FMUs (closed-loop tests)."""
from __future__ import annotations

from pathlib import Path

from rom2fmu.fmu.export import build_fmu
from rom2fmu.fmu.outlet import build_rcr_fmu
from rom2fmu.network.model import Network


def external_outlet_parts(network: Network, folder: Path) -> tuple[Path, dict[str, Path]]:
    """``folder/netx.fmu`` (``network`` with every outlet a port) and, for each outlet cap, an RCR
    FMU of that cap's own values; returns the network FMU and cap -> outlet FMU."""
    net = folder / "netx.fmu"
    build_fmu(network, net, outlets_external=True)
    outlets = {}
    for cap in (v.outlet_bc for v in network.vessels if v.outlet_bc):
        v = network.boundary_condition(cap).values
        outlets[cap] = folder / f"{cap}.fmu"
        build_rcr_fmu(outlets[cap], v["Rp"], v["C"], v["Rd"], v["Pd"])
    return net, outlets
