"""One FMU of a whole closed loop, solved at once: ``monolithic_fmu(heart, network, "loop.fmu")``.

Where every part is rom2fmu's (a heart, a network and outlet models, as FMU files or as
networks), the parts are merged into ONE network (``rom2fmu.closed_loop.compose``: the
heart's port joined to the network's inlet, each outlet model to its outlet) and exported as
one FMU: the equations a co-simulation couples are solved together by one Newton iteration
per step, so the loop is as stable as the network alone and its result is the monolithic
reference run's (``rom2fmu.closed_loop.reference``), at any communication step.

The FMU has no inputs. Its variables keep the names a coupled FMU of the same parts gives them
(``<part>.<name>``, parts ``heart``, ``network`` and each outlet's cap):

- outputs: ``heart.Q_ao``, ``heart.P_lv``, ``heart.Q_mv``; ``network.P_in``, ``network.P_<cap>``,
  ``network.Q_<cap>``; each outlet model's outputs (``RCR_1.P_in``...);
- tunable parameters: the heart's (``heart.LV.Emax``...), the network's outlet values
  (``network.RCR_1.Rp``...), the outlet models' (``RCR_1.RCR.Rp``...), one ``dt`` [s];
- fixed parameters: the heart's timing ``heart.period``, ``heart.LV.t_active``, ``heart.LV.t_twitch``.

It starts where a co-simulation of the parts starts (the network at its steady state for its
mean inflow, the heart at rest: ``cosimulation_start``). CGS units.
"""
from __future__ import annotations

import json
import os
import zipfile
from dataclasses import replace
from pathlib import Path

from fmpy import read_model_description

from rom2fmu.closed_loop.circulation import CirculationParameters, circulation_heart_network, circulation_network, \
    is_circulation_heart
from rom2fmu.closed_loop.compose import closed_loop_network, cosimulation_start, inlet_condition, port_vessel, \
    with_outlets
from rom2fmu.closed_loop.heart import AORTA, HeartParameters, heart_network
from rom2fmu.errors import InputError
from rom2fmu.fmu.heart import heart_timing, interface_of, write_loop_fmu
from rom2fmu.fmu.interface import FmuInterface, FmuVariable, build_interface, cap_names
from rom2fmu.fmu.packaging import BuiltFmu
from rom2fmu.network.model import Network
from rom2fmu.network.svzerod_json import network_from_dict, network_to_dict
from rom2fmu.progress import Progress

Part = str | os.PathLike[str] | Network


def is_rom2fmu_fmu(path: str | os.PathLike[str]) -> bool:
    """Whether ``path`` is an FMU rom2fmu wrote (its network travels in ``resources/network.json``)."""
    try:
        with zipfile.ZipFile(path) as zf:
            return "resources/network.json" in zf.namelist() and \
                read_model_description(str(path)).generationTool.startswith("rom2fmu")
    except (OSError, zipfile.BadZipFile, KeyError, AttributeError):
        return False


def _network_of(part: Part, name: str) -> tuple[Network, list[str]]:
    """The network of a part given as a network or as a rom2fmu FMU file, and the inputs other
    than its port (a network FMU's external outlets ``P_<cap>``)."""
    if isinstance(part, Network):
        return part, []
    path = Path(part)
    if not path.is_file():
        raise InputError(f"{path}: {name} FMU: file not found; give the path of an .fmu file")
    if not is_rom2fmu_fmu(path):
        raise InputError(f"{path}: {name} FMU: not written by rom2fmu, so its equations cannot be merged; "
                         f"couple it as an FMU instead (mode='explicit')")
    inputs = [v.name for v in read_model_description(str(path)).modelVariables if v.causality == "input"]
    port = "P_ao" if name == "heart" else "Q_in"
    if inputs[:1] != [port]:
        raise InputError(f"{path}: {name} FMU: its first input is {inputs[:1] or 'none'}, a closed loop needs "
                         f"{port}; export the {name} with rom2fmu's defaults (inlet_pressure=False)")
    with zipfile.ZipFile(path) as zf:
        return network_from_dict(json.loads(zf.read("resources/network.json")), source=str(path)), inputs[1:]


def _renamed(var: FmuVariable, part: str, blocks: dict[str, str]) -> FmuVariable:
    """``var`` as ``<part>.<name>``, bound to the merged network's blocks (``blocks``: old -> new)."""
    kind, *rest = var.binding
    return replace(var, name=f"{part}.{var.name}", binding=(kind, blocks.get(rest[0], rest[0]), *rest[1:]))


def _part_variables(part: str, iface: FmuInterface, blocks: dict[str, str], dropped: set[str]) -> list[FmuVariable]:
    """The outputs and tunable parameters of a part's FMU, renamed; inputs, the time step, steady
    start values and fixed network values go (the merged FMU has one ``dt`` and its own start),
    and so do the parameters of conditions in ``dropped`` (replaced by outlet models)."""
    out = []
    for var in iface.variables:
        kind = var.binding[0]
        if kind in ("output_pressure", "output_flow") or (kind == "parameter" and var.binding[1] not in dropped):
            out.append(_renamed(var, part, blocks))
    return out


def _cap_bcs(network: Network, outlets: dict[str, Part]) -> dict[str, Part]:
    """Outlet models keyed by the condition they replace (``outlets`` is keyed by cap or condition)."""
    by_cap = {cap: bc for bc, cap in cap_names(network).items()}
    outlet_bcs = {v.outlet_bc for v in network.vessels if v.outlet_bc}
    keyed = {}
    for cap, model in outlets.items():
        bc = by_cap.get(cap, cap)
        if bc not in outlet_bcs:
            raise InputError(f"network: outlets: {cap} is not an outlet of the network (outlets: "
                             f"{', '.join(sorted(outlet_bcs))}); key each outlet model by its cap")
        keyed[bc] = model
    return keyed


def _is_in(loop: Network, var: FmuVariable) -> bool:
    """Whether a parameter's condition value is still in the merged network (an outlet draining
    into the closed-loop heart has no Pd); other variables always are."""
    if var.binding[0] != "parameter":
        return True
    bcs = {bc.name: bc for bc in loop.boundary_conditions}
    return var.binding[1] not in bcs or var.binding[2] in bcs[var.binding[1]].values


def monolithic_fmu(heart: HeartParameters | CirculationParameters | Part | None, network: Part, output: str | os.PathLike[str], *,
                   outlets: dict[str, Part] | None = None, with_loader: bool = True,
                   progress: Progress | None = None) -> BuiltFmu:
    """Write the closed loop of ``heart`` (a heart FMU, its network, ``HeartParameters`` or
    ``CirculationParameters``: the closed-loop heart, into whose right atrium the outlets drain),
    ``network`` (a network FMU or network) and outlet models (``outlets``: cap -> outlet FMU or
    network, for outlets a network FMU takes from outside) as ONE network FMU to ``output``."""
    progress = progress or Progress.silent()
    output = Path(output)
    if output.suffix.lower() != ".fmu":
        raise InputError(f"{output}: output: an FMU file must end in .fmu; name it e.g. loop.fmu")
    progress.stage("merging the parts into one network")
    if isinstance(heart, CirculationParameters):
        heart_net = circulation_heart_network(heart)
    elif heart is None or isinstance(heart, HeartParameters):
        heart_net = heart_network(heart)
    else:
        heart_net = _network_of(heart, "heart")[0]
    arterial, external = _network_of(network, "network")
    models = {bc: _network_of(m, f"outlet {bc}")[0] for bc, m in _cap_bcs(arterial, outlets or {}).items()}
    caps = cap_names(arterial)
    covered = {f"P_{caps.get(bc, bc)}" for bc in models}
    missing = [name.removeprefix("P_") for name in external if name not in covered]
    if missing:
        raise InputError(f"{network}: outlets {', '.join(missing)} are external (the FMU takes their pressure); "
                         f"give an outlet model for each (outlets={{cap: 'out.fmu'}})")
    full = with_outlets(arterial, models)
    if is_circulation_heart(heart_net):
        loop = circulation_network(full, heart_net)
    else:
        loop = closed_loop_network(full, heart_net, initial_condition=cosimulation_start(full, heart_net))

    inlet = inlet_condition(arterial)
    inlet_vessel = port_vessel(full, inlet, "network")[0]
    net_blocks = {inlet: inlet_vessel}
    variables = _part_variables("heart", interface_of(heart_net), {AORTA: inlet_vessel}, set())
    for bc, model in models.items():
        model_inlet = inlet_condition(model, f"outlet model {bc}")
        net_blocks[bc] = f"{bc}.{port_vessel(model, model_inlet)[0]}"
        renames = {b.name: f"{bc}.{b.name}" for b in model.boundary_conditions} | {model_inlet: net_blocks[bc]}
        variables += _part_variables(caps.get(bc, bc), build_interface(model), renames, set())
    variables = _part_variables("network", build_interface(arterial), net_blocks, set(models)) + variables
    variables = [v for v in variables if _is_in(loop, v)]
    variables.sort(key=lambda v: v.causality != "output")  # outputs first: the slave wants them contiguous
    data = network_to_dict(loop)
    for name, (paths, value, description) in heart_timing(data).items():
        variables.append(FmuVariable(f"heart.{name}", 0, "parameter", "fixed", "s", description,
                                     ("network_value", paths), value, "exact"))
    variables.append(FmuVariable("dt", 0, "parameter", "tunable", "s",
                                 "internal time step of the generalized-alpha solver", ("time_step",), 0.0, "exact"))
    variables = [replace(v, value_reference=k) for k, v in enumerate(variables)]
    iface = FmuInterface(variables, loop, inlet, [], [])
    heart_kind = "closed-loop heart" if loop.closed_loop_heart is not None else "heart"
    description = (f"closed loop solved as one network: {heart_kind}, {len(arterial.vessels)}-vessel network"
                   f"{f', outlet models {chr(44).join(models)}' if models else ''}; no inputs")
    return write_loop_fmu(output, iface, description, period=float(loop.simulation_parameters.cardiac_period),
                          with_loader=with_loader, progress=progress)
