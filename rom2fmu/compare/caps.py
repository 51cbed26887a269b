"""Which vessel end of a 0D network is which cap, and which model cap is which reference cap.

A cap of an svZeroDSolver network is a vessel end carrying a boundary condition: the inlet
cap is the vessel inlet with the FLOW (or PRESSURE) condition, each outlet cap a vessel outlet
with its RCR / RESISTANCE / CORONARY / ... condition. The cap is named by the condition's
``bc_name`` (networks built by rom2fmu name their conditions by cap; SimVascular's own
models use ``RCR_0`` ...). Matching model caps to reference caps goes, in this order, by a
mapping file, by equal names, or by equal RCR values (``rcr_by_cap`` in the reference).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from rom2fmu.errors import InputError
from rom2fmu.network.jsonfile import read_json
from rom2fmu.textfile import read_text


@dataclass(frozen=True)
class CapEnd:
    """One cap of a network: the vessel end that carries a boundary condition.

    Attributes:
        name: the cap name: the face name where the network records it (``_rom2fmu_caps``,
            written by rom2fmu's builder), else the condition's ``bc_name``.
        bc_name: the condition's ``bc_name`` (the solver's and the FMU's name for the cap).
        vessel: ``vessel_name`` of the vessel the cap sits on.
        end: ``"inlet"`` or ``"outlet"``: which end of that vessel.
        bc_type: the condition's ``bc_type`` (``FLOW``, ``RCR``, ...).
        bc_values: the condition's ``bc_values``.
    """

    name: str
    bc_name: str
    vessel: str
    end: str
    bc_type: str
    bc_values: Mapping[str, Any]


@dataclass(frozen=True)
class NetworkCaps:
    """The caps of a network, its inflow period and its branches (for interior plots).

    Attributes:
        caps: every cap, the inlet first.
        period_s: period of the inlet condition [s] (``t[-1] - t[0]``), or None when constant.
        branches: branch name -> [(vessel_name, vessel_length_cm), ...] in flow order, for
            vessels named ``branch<B>_seg<S>`` (SimVascular's and rom2fmu's naming).
        source: the network file, for messages.
        probes: output points inside branches (``_rom2fmu_probes`` of a network built with
            probes: name -> vessel end), compared like caps where the reference names them.
    """

    caps: tuple[CapEnd, ...]
    period_s: float | None
    branches: dict[str, list[tuple[str, float]]]
    source: str
    probes: tuple[CapEnd, ...] = ()

    @property
    def inlet(self) -> CapEnd:
        return self.caps[0]

    @property
    def rcr_values(self) -> dict[str, Mapping[str, Any]]:
        """Cap name -> ``bc_values`` of every RCR outlet."""
        return {c.name: c.bc_values for c in self.caps if c.bc_type == "RCR"}


def read_network_caps(path: str | Path) -> NetworkCaps:
    """Read the caps of an svZeroDSolver JSON network (``network_caps``) or a 1D deck (``deck_caps``)."""
    path = Path(path)
    if path.suffix.lower() == ".in":
        from rom2fmu.oned import read_deck

        return deck_caps(read_deck(path), str(path))
    return network_caps(read_json(path, "the network", "an svZeroDSolver JSON file"), str(path))


def network_caps(config: Mapping[str, Any], source: str = "network") -> NetworkCaps:
    """Find the caps of an svZeroDSolver network given as a dict.

    Raises ``InputError`` when the network has no vessel with an inlet condition, more than
    one, or names a condition it does not define. Cap names come from ``_rom2fmu_caps``
    (cap name -> {"vessel", "end", "bc_name"}) where present, else from ``bc_name``.
    """
    if not isinstance(config, Mapping) or "vessels" not in config or "boundary_conditions" not in config:
        raise InputError(f"{source}: top level: needs 'vessels' and 'boundary_conditions'; give an svZeroDSolver network JSON")
    bcs = {bc.get("bc_name"): bc for bc in config["boundary_conditions"]}
    face_of = {(c.get("vessel"), c.get("end")): face for face, c in (config.get("_rom2fmu_caps") or {}).items()}
    inlets: list[CapEnd] = []
    outlets: list[CapEnd] = []
    for vessel in config["vessels"]:
        for end, name in (vessel.get("boundary_conditions") or {}).items():
            if end not in ("inlet", "outlet"):
                continue
            if name not in bcs:
                raise InputError(
                    f"{source}: vessel {vessel.get('vessel_name')!r}: names boundary condition {name!r}, "
                    "which 'boundary_conditions' does not define; add it or fix the name"
                )
            bc = bcs[name]
            cap_name = face_of.get((vessel["vessel_name"], end), name)
            cap = CapEnd(cap_name, name, vessel["vessel_name"], end, bc.get("bc_type", ""), bc.get("bc_values", {}))
            (inlets if end == "inlet" else outlets).append(cap)
    if len(inlets) != 1:
        raise InputError(
            f"{source}: vessels: {len(inlets)} vessels carry an inlet condition ({[c.name for c in inlets]}); "
            "cap comparison needs a network with exactly one inlet"
        )
    t = inlets[0].bc_values.get("t")
    period = float(t[-1] - t[0]) if isinstance(t, list) and len(t) > 1 else None
    names = {v.get("vessel_name") for v in config["vessels"]}
    probes = []
    for name, at in (config.get("_rom2fmu_probes") or {}).items():
        if not isinstance(at, Mapping) or at.get("vessel") not in names or at.get("end") not in ("inlet", "outlet"):
            raise InputError(f"{source}: _rom2fmu_probes: {name!r}: needs the 'vessel' (a vessel_name) and its "
                             "'end' (inlet or outlet); rebuild the network or remove the entry")
        probes.append(CapEnd(str(name), str(name), at["vessel"], at["end"], "PROBE", {}))
    return NetworkCaps(tuple(inlets + outlets), period, _branches(config["vessels"]), source, tuple(probes))


def deck_caps(model: Any, source: str = "deck") -> NetworkCaps:
    """The caps of an svOneDSolver deck (a ``rom2fmu.oned.OneDModel``).

    The inlet cap is the inlet end of the segment no other segment feeds, named by the inlet
    table (``SOLVEROPTIONS``); each outlet cap is the outlet end of a segment with an outlet
    condition, named by its table without a trailing ``_BC`` (rom2fmu's decks name the table
    ``<cap>_BC``). RCR tables give the RCR values for pairing caps.
    """
    fed = {seg.out_node for seg in model.segments}
    roots = [seg for seg in model.segments if seg.in_node not in fed]
    if len(roots) != 1 or model.options is None:
        raise InputError(f"{source}: SEGMENT: {len(roots)} segments start the tree; cap comparison needs one inlet")
    inlet_table = model.tables.get(model.options.inlet_table)
    times = list(inlet_table.times) if inlet_table is not None else []
    inlet = CapEnd(model.options.inlet_table, model.options.inlet_table, roots[0].name, "inlet",
                   model.options.inlet_type, {"t": times, "Q": list(inlet_table.values) if inlet_table else []})
    outlets = []
    for seg in model.segments:
        if seg.outlet == "NOBOUND":
            continue
        table = model.tables.get(seg.outlet_table)
        values: dict[str, float] = {}
        if seg.outlet == "RCR" and table is not None and len(table.values) >= 3:
            values = dict(zip(("Rp", "C", "Rd", "Pd"), table.values))
        name = seg.outlet_table.removesuffix("_BC") if seg.outlet_table != "NONE" else seg.name
        outlets.append(CapEnd(name, seg.outlet_table, seg.name, "outlet", seg.outlet, values))
    period = float(times[-1] - times[0]) if len(times) > 1 else None
    vessels = [{"vessel_name": seg.name, "vessel_length": seg.length_cm} for seg in model.segments]
    return NetworkCaps(tuple([inlet] + outlets), period, _branches(vessels), source)


def _branches(vessels: list[Mapping[str, Any]]) -> dict[str, list[tuple[str, float]]]:
    """Vessels named ``branch<B>_seg<S>`` grouped by branch, segments in order."""
    found: dict[str, list[tuple[int, str, float]]] = {}
    for vessel in vessels:
        name = str(vessel.get("vessel_name", ""))
        branch, sep, seg = name.partition("_seg")
        if not (sep and branch.startswith("branch") and seg.isdigit() and "vessel_length" in vessel):
            continue
        found.setdefault(branch, []).append((int(seg), name, float(vessel["vessel_length"])))
    return {b: [(n, length) for _, n, length in sorted(segs)] for b, segs in found.items()}


def read_mapping(path: str | Path) -> dict[str, str]:
    """Read a cap mapping file: a JSON (or YAML) object ``{model cap: reference cap}``."""
    path = Path(path)
    expected = "a JSON or YAML object model cap -> reference cap"
    if path.suffix.lower() not in (".yaml", ".yml"):
        data = read_json(path, "the mapping", expected)
    else:
        import yaml

        text = read_text(path, "the mapping", expected)
        try:
            data = yaml.safe_load(text)
        except yaml.YAMLError as err:
            raise InputError(f"{path}: cannot parse the mapping ({err}); give {expected}") from None
    if not isinstance(data, dict) or not all(isinstance(k, str) and isinstance(v, str) for k, v in data.items()):
        raise InputError(f"{path}: top level: must be an object mapping model cap names to reference cap names")
    return data


def match_caps(
    model_caps: list[str],
    model_inlet: str,
    reference_caps: list[str],
    reference_inlet: str,
    *,
    reference_source: str,
    mapping: Mapping[str, str] | None = None,
    mapping_source: str = "mapping",
    model_rcr: Mapping[str, Mapping[str, Any]] | None = None,
    rcr_by_cap: Mapping[str, Mapping[str, float]] | None = None,
) -> tuple[dict[str, str], str]:
    """Pair every reference cap with a model cap.

    Returns (reference cap -> model cap, how the pairing was found). With ``mapping`` (model
    cap -> reference cap) it is used as given and must cover every reference cap. Otherwise
    caps pair by equal names, then the inlets pair with each other, then the remaining
    reference caps pair by equal RCR values: ``rcr_by_cap`` of the reference against
    ``model_rcr`` (model cap -> its RCR ``bc_values``), relative tolerance 1e-6 on Rp, C
    and Rd. A reference cap left unpaired, a name that neither side has, or an ambiguous
    RCR match is an ``InputError``.
    """
    model_names = list(model_caps)

    if mapping is not None:
        for m_name, r_name in mapping.items():
            if m_name not in model_names:
                raise InputError(f"{mapping_source}: {m_name!r}: not a cap of the model "
                                 f"(caps: {', '.join(model_names)}); fix the name")
            if r_name not in reference_caps:
                raise InputError(
                    f"{mapping_source}: {m_name!r}: maps to {r_name!r}, not a cap of the reference "
                    f"(caps: {', '.join(reference_caps)}); fix the name"
                )
        pairs = {r: m for m, r in mapping.items()}
        if len(pairs) != len(mapping):
            raise InputError(f"{mapping_source}: two model caps map to the same reference cap; map each cap once")
        missing = [r for r in reference_caps if r not in pairs]
        if missing:
            raise InputError(f"{mapping_source}: reference caps {', '.join(missing)}: missing from the mapping; "
                             "add an entry for each")
        return pairs, f"mapping file {mapping_source}"

    pairs = {r: r for r in reference_caps if r in model_names}
    basis = ["equal names"] if pairs else []
    if reference_inlet not in pairs and model_inlet not in pairs.values():
        pairs[reference_inlet] = model_inlet
        basis.append("inlet to inlet")
    left = [r for r in reference_caps if r not in pairs]
    if left and rcr_by_cap:
        free = [m for m in (model_rcr or {}) if m not in pairs.values()]
        for r_name in left:
            if r_name not in rcr_by_cap:
                continue
            hits = [m for m in free if _same_rcr(model_rcr[m], rcr_by_cap[r_name])]
            if len(hits) > 1:
                raise InputError(
                    f"{reference_source}: rcr_by_cap: {r_name!r}: RCR values equal those of several model caps "
                    f"({', '.join(hits)}); give a mapping file (mapping=)"
                )
            if hits:
                pairs[r_name] = hits[0]
                free.remove(hits[0])
        basis.append("equal RCR values (rcr_by_cap)")
    left = [r for r in reference_caps if r not in pairs]
    if left:
        raise InputError(
            f"{reference_source}: caps {', '.join(left)}: no model cap has this name"
            + (" or equal RCR values" if rcr_by_cap else "")
            + f" (model caps: {', '.join(model_names)}); give a mapping file (mapping=) model cap -> reference cap"
        )
    return pairs, ", ".join(basis)


def _same_rcr(model_values: Mapping[str, Any], ref_values: Mapping[str, float]) -> bool:
    keys = ("Rp", "C", "Rd")
    try:
        a = np.array([float(model_values[k]) for k in keys])
        b = np.array([float(ref_values[k]) for k in keys])
    except (KeyError, TypeError, ValueError):
        return False
    return bool(np.allclose(a, b, rtol=1e-6, atol=0.0))
