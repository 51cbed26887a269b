"""rom2fmu: 3D vascular surfaces to 0D/1D reduced-order blood-flow models, shipped as FMUs.

Scripts and notebooks:

    import rom2fmu
    table = rom2fmu.simulate("network.json")      # or a dict, or a Network
    table.where("branch0_seg0")["pressure_in"]     # svZeroDSolver's columns
    table.to_pandas()                              # if pandas is installed
"""
from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

if TYPE_CHECKING:
    from rom2fmu.network.model import Network
    from rom2fmu.solver.simulate import ResultTable


def simulate(config: "str | os.PathLike[str] | dict[str, Any] | Network", progress: Any = None) -> "ResultTable":
    """Simulate an svZeroDSolver network (a JSON path, its dict, or a ``Network``).

    Returns the table svZeroDSolver writes (vessel- or variable-based, as the network's
    output options say). Raises ``rom2fmu.errors.InputError`` for bad input.
    """
    from rom2fmu.network.model import Network
    from rom2fmu.network.svzerod_json import load_network, network_from_dict
    from rom2fmu.solver.simulate import simulate_network

    if isinstance(config, Network):
        network = config
    elif isinstance(config, dict):
        network = network_from_dict(config)
    else:
        network = load_network(config)
    return simulate_network(network, progress=progress)
