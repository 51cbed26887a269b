"""svOneDSolver input decks: read one into a :class:`OneDModel`, write one back.

The format (CGS, one card per line, whitespace or commas between fields, ``#`` starts a
comment) is described in ``docs/oned.md``. Every problem is reported as an ``InputError``
naming the file and the line, so a user can fix the deck without reading code.
"""
from __future__ import annotations

import math
import os

from rom2fmu.oned.deck_checks import (
    Where,
    check_file_part,
    check_material,
    check_options,
    check_outlet_values,
    check_segment,
)
from rom2fmu.oned.model import (
    DataTable,
    Joint,
    Material,
    Node,
    OneDModel,
    Segment,
    SolverOptions,
)
from rom2fmu.textfile import read_text

# card name -> (field names, parser per field); the card's name is not a field
_SEGMENT_FIELDS = (
    ("name", str), ("id", int), ("length_cm", float), ("n_elements", int), ("in_node", str),
    ("out_node", str), ("area_in_cm2", float), ("area_out_cm2", float), ("q0_ml_s", float),
    ("material", str), ("loss", str), ("branch_angle", float), ("upstream_segment", int),
    ("branch_segment", int), ("outlet", str), ("outlet_table", str),
)
_SOLVER_FIELDS = (
    ("dt_s", float), ("save_every", int), ("n_steps", int), ("quad_points", int),
    ("inlet_table", str), ("inlet_type", str), ("newton_tol", float), ("conservative", int),
    ("stabilization", int),
)
_MATERIAL_FIELDS = {
    "OLUFSEN": ("density_g_cm3", "viscosity_poise", "pref_barye", "zeta", "k1", "k2", "k3"),
    "LINEAR": ("density_g_cm3", "viscosity_poise", "pref_barye", "zeta", "k1"),
    "SMALL_DISPLACEMENT": ("density_g_cm3", "viscosity_poise", "pref_barye", "zeta", "k1"),  # rom2fmu's own
}
# minimum number of rows of a boundary table per outlet type
_TABLE_ROWS = {"RESISTANCE": (1, 2), "RCR": (3, 4), "PRESSURE": (1, None), "PRESSURE_WAVE": (2, None)}


def _tokens(line: str) -> list[str]:
    return line.split("#", 1)[0].replace(",", " ").split()


def _parse(where: Where, card: str, label: str, text: str, kind: type):
    try:
        if kind is int:
            value = float(text)
            if not value.is_integer():
                raise ValueError(text)
            return int(value)
        value = kind(text)
        if kind is float and not math.isfinite(value):
            raise ValueError(text)
        return value
    except ValueError:
        raise where.error(f"{card} {label}", f"'{text}' is not a {kind.__name__}",
                          f"write a {'whole number' if kind is int else 'number'} there") from None


def _fields(where: Where, card: str, toks: list[str], spec, optional_from: int | None = None) -> dict:
    n = len(spec)
    need = n if optional_from is None else optional_from
    if not need <= len(toks) <= n:
        count = f"{n}" if optional_from is None else f"{need} to {n}"
        names = " ".join(name for name, _ in spec)
        raise where.error(card, f"{len(toks)} fields where {count} are expected",
                          f"write '{card} {names}'")
    return {name: _parse(where, card, name, tok, kind) for (name, kind), tok in zip(spec, toks)}


def read_deck(path_or_text: str | os.PathLike[str]) -> OneDModel:
    """Read an svOneDSolver deck from a file path, or from the deck text itself.

    A string containing a newline is taken as deck text (reported as ``<deck text>`` in
    errors); anything else as a path. Raises ``InputError`` naming file and line.
    """
    if isinstance(path_or_text, str) and "\n" in path_or_text:
        text, source = path_or_text, "<deck text>"
    else:
        source = str(path_or_text)
        text = read_text(path_or_text, "the deck", "an svOneDSolver .in file")
    return _read_text(text, source)


def _read_text(text: str, source: str) -> OneDModel:
    where = Where(source)
    model = OneDModel(name="", source=source)
    lists: dict[str, tuple[str, int, tuple[int, ...]]] = {}  # name -> (kind, line, ids)
    table_lines: dict[str, int] = {}
    raw_joints: list[tuple[int, str, str, str, str]] = []
    segment_lines: dict[int, int] = {}
    table_name: str | None = None
    table_rows: list[tuple[float, float]] = []
    table_line = 0
    option_line = 0

    for where.line, line in enumerate(text.splitlines(), start=1):
        toks = _tokens(line)
        if not toks:
            continue
        if table_name is not None:
            if toks[0].upper() == "ENDDATATABLE":
                if not table_rows:
                    raise where.error(f"DATATABLE {table_name}", "the table has no rows",
                                      "add 'time value' rows before ENDDATATABLE")
                model.tables[table_name] = DataTable(
                    table_name, tuple(t for t, _ in table_rows), tuple(v for _, v in table_rows))
                table_name = None
                continue
            if len(toks) % 2:
                raise where.error(f"DATATABLE {table_name}", f"'{line.strip()}' is not 'time value' pairs",
                                  "write two numbers per row, or close the table with ENDDATATABLE")
            vals = [_parse(where, f"DATATABLE {table_name}", "row", t, float) for t in toks]
            table_rows.extend(zip(vals[0::2], vals[1::2]))
            continue

        card, args = toks[0].upper(), toks[1:]
        if card == "MODEL":
            if len(args) != 1:
                raise where.error("MODEL", f"{len(args)} fields where 1 is expected", "write 'MODEL name'")
            check_file_part(where, "MODEL", args[0])
            model.name = args[0]
        elif card == "NODE":
            f = _fields(where, card, args, (("name", str), ("x_cm", float), ("y_cm", float), ("z_cm", float)))
            model.nodes.append(Node(**f))
        elif card == "JOINT":
            f = _fields(where, card, args, (("name", str), ("node", str), ("inlets", str), ("outlets", str)))
            raw_joints.append((where.line, f["name"], f["node"], f["inlets"], f["outlets"]))
        elif card in ("JOINTINLET", "JOINTOUTLET"):
            if len(args) < 2:
                raise where.error(card, "the list name and count are missing", f"write '{card} name n id1 .. idn'")
            count = _parse(where, card, "count", args[1], int)
            ids = tuple(_parse(where, card, "segment id", t, int) for t in args[2:])
            if count != len(ids) or count < 1:
                raise where.error(f"{card} {args[0]}", f"count {count} but {len(ids)} segment ids follow",
                                  "make the count equal the number of listed segment ids (at least 1)")
            if len(set(ids)) < len(ids):
                twice = next(i for i in ids if ids.count(i) > 1)
                raise where.error(f"{card} {args[0]}", f"segment id {twice} is listed twice",
                                  "list each segment once")
            lists[args[0]] = (card, where.line, ids)
        elif card == "SEGMENT":
            f = _fields(where, card, args, _SEGMENT_FIELDS)
            f["loss"], f["outlet"] = f["loss"].upper(), f["outlet"].upper()
            check_file_part(where, f"SEGMENT {f['name']}", f["name"])
            check_segment(where, f)
            if f["id"] in segment_lines:
                raise where.error(f"SEGMENT {f['name']}", f"id {f['id']} is also used on line {segment_lines[f['id']]}",
                                  "give every segment its own id")
            segment_lines[f["id"]] = where.line
            model.segments.append(Segment(**f))
        elif card == "DATATABLE":
            if len(args) != 2 or args[1].upper() != "LIST":
                raise where.error("DATATABLE", f"'{line.strip()}' is not 'DATATABLE name LIST'",
                                  "only LIST tables exist: write 'DATATABLE name LIST'")
            if args[0] in model.tables:
                raise where.error(f"DATATABLE {args[0]}", "the name is used twice", "rename one of the tables")
            table_name, table_rows, table_line = args[0], [], where.line
            table_lines[table_name] = where.line
        elif card == "SOLVEROPTIONS":
            f = _fields(where, card, args, _SOLVER_FIELDS)
            f["inlet_type"] = f["inlet_type"].upper()
            f["conservative"], f["stabilization"] = bool(f["conservative"]), bool(f["stabilization"])
            check_options(where, f)
            model.options = SolverOptions(**f)
            option_line = where.line
        elif card == "MATERIAL":
            if len(args) < 2 or args[1].upper() not in _MATERIAL_FIELDS:
                raise where.error("MATERIAL", f"'{' '.join(args[1:2])}' is not a material type",
                                  "write 'MATERIAL name OLUFSEN rho mu pref zeta k1 k2 k3' or "
                                  "'MATERIAL name LINEAR|SMALL_DISPLACEMENT rho mu pref zeta k1'")
            kind = args[1].upper()
            names = _MATERIAL_FIELDS[kind]
            f = _fields(where, f"MATERIAL {kind}", args[2:], tuple((n, float) for n in names))
            check_material(where, args[0], kind, f)
            model.materials[args[0]] = Material(name=args[0], kind=kind, **f)
        elif card == "OUTPUT":
            if len(args) < 1 or args[0].upper() not in ("TEXT", "VTK", "BOTH"):
                raise where.error("OUTPUT", f"'{' '.join(args)}' is not an output type", "write 'OUTPUT TEXT' (or VTK, BOTH)")
            model.output = args[0].upper()
        else:
            raise where.error(card, "unknown card", "use MODEL, NODE, JOINT, JOINTINLET, JOINTOUTLET, SEGMENT, "
                              "DATATABLE, SOLVEROPTIONS, MATERIAL or OUTPUT (comments start with #)")

    if table_name is not None:
        where.line = table_line
        raise where.error(f"DATATABLE {table_name}", "the table is never closed", "end it with ENDDATATABLE")
    _link(model, where, lists, raw_joints, segment_lines, option_line)
    check_outlet_values(model, where, table_lines)
    return model


def _link(model: OneDModel, where: Where, lists, raw_joints, segment_lines, option_line) -> None:
    """Resolve names between cards; report the line of the card that refers to a missing item."""
    if not model.name:
        where.line = 1
        raise where.error("MODEL", "the deck has no MODEL card", "add 'MODEL name' (the prefix of the output files)")
    if not model.segments:
        raise where.error("SEGMENT", "the deck has no segments", "add at least one SEGMENT card")
    if model.options is None:
        raise where.error("SOLVEROPTIONS", "the deck has no SOLVEROPTIONS card",
                          "add 'SOLVEROPTIONS dt saveEvery nSteps quadPoints inletTable FLOW tol 1 1'")
    node_names = {n.name for n in model.nodes}
    ids = model.segment_index()
    for seg in model.segments:
        where.line = segment_lines[seg.id]
        item = f"SEGMENT {seg.name}"
        if seg.material not in model.materials:
            raise where.error(item, f"material '{seg.material}' is not defined", "add a MATERIAL card with that name")
        if model.nodes and (seg.in_node not in node_names or seg.out_node not in node_names):
            raise where.error(item, f"node '{seg.in_node}' or '{seg.out_node}' is not defined", "add the NODE cards")
        if seg.outlet != "NOBOUND":
            table = model.tables.get(seg.outlet_table)
            if table is None:
                raise where.error(item, f"outlet table '{seg.outlet_table}' is not defined",
                                  f"add 'DATATABLE {seg.outlet_table} LIST' with the {seg.outlet} parameters")
            lo, hi = (6, None) if seg.outlet == "CORONARY" else _TABLE_ROWS[seg.outlet]
            n = len(table.values)
            if n < lo or (hi is not None and n > hi):
                want = {"RESISTANCE": "R [Pd]", "RCR": "Rp C Rd [Pd]", "PRESSURE": "P",
                        "PRESSURE_WAVE": "(t, P) rows",
                        "CORONARY": "Ra1 Ra2 Ca Cc Rv1 Pv (time -1) then (t, P_LV) rows"}[seg.outlet]
                raise where.error(item, f"table '{table.name}' has {n} rows for {seg.outlet}",
                                  f"give the rows {want}")
            if seg.outlet == "CORONARY" and (any(t >= 0 for t in table.times[:6]) or n < 8):
                raise where.error(item, f"coronary table '{table.name}' needs 6 parameter rows with negative "
                                  "times and at least 2 (t, P_LV) rows",
                                  "write Ra1 Ra2 Ca Cc Rv1 Pv with time -1, then the P_LV wave")
        if seg.loss == "STENOSIS" and seg.upstream_segment not in ids:
            raise where.error(item, f"upstream segment {seg.upstream_segment} does not exist",
                              "give the id of the segment upstream of the stenosis")
    in_joint, out_joint = set(), set()
    for line, name, node, in_name, out_name in raw_joints:
        where.line = line
        groups = []
        for list_name, kind in ((in_name, "JOINTINLET"), (out_name, "JOINTOUTLET")):
            if list_name not in lists or lists[list_name][0] != kind:
                raise where.error(f"JOINT {name}", f"{kind} list '{list_name}' is not defined",
                                  f"add '{kind} {list_name} n id1 .. idn'")
            bad = [i for i in lists[list_name][2] if i not in ids]
            if bad:
                where.line = lists[list_name][1]
                raise where.error(f"{kind} {list_name}", f"segment id {bad[0]} does not exist", "list ids of SEGMENT cards")
            groups.append(lists[list_name][2])
        own = set(groups[0]) & set(groups[1])
        if own:
            raise where.error(f"JOINT {name}", f"segment {min(own)} is both an inlet and an outlet of the joint",
                              "list a segment in the joint's JOINTINLET (it ends there) or its JOINTOUTLET "
                              "(it starts there), not both")
        for i in groups[1]:
            if i == model.segments[0].id:
                raise where.error(f"JOINT {name}", f"segment {i} leaves the joint but is the network's inlet "
                                  "segment (the first SEGMENT card, where the inflow enters)",
                                  "put the inlet segment's card first and list it in no JOINTOUTLET")
            if i in out_joint:
                raise where.error(f"JOINT {name}", f"segment {i} starts at two joints",
                                  "attach each segment inlet to one joint")
            out_joint.add(i)
        for i in groups[0]:
            if i in in_joint:
                raise where.error(f"JOINT {name}", f"segment {i} ends in two joints", "attach each segment outlet to one joint")
            in_joint.add(i)
            if model.segments[ids[i]].outlet != "NOBOUND":
                raise where.error(f"JOINT {name}", f"segment {i} enters the joint but has outlet condition "
                                  f"{model.segments[ids[i]].outlet}", "give it NOBOUND, or remove it from the JOINTINLET list")
        model.joints.append(Joint(name, node, groups[0], groups[1]))
    for seg in model.segments:
        if seg.outlet == "NOBOUND" and seg.id not in in_joint:
            where.line = segment_lines[seg.id]
            raise where.error(f"SEGMENT {seg.name}", "the outlet is neither in a joint nor given a condition",
                              "give it RESISTANCE, RCR, CORONARY or PRESSURE with a table, or list it in a JOINTINLET")
    opts = model.options
    where.line = option_line
    table = model.tables.get(opts.inlet_table)
    if table is None:
        raise where.error("SOLVEROPTIONS", f"inlet table '{opts.inlet_table}' is not defined",
                          f"add 'DATATABLE {opts.inlet_table} LIST' with (time, {opts.inlet_type.lower()}) rows")
    if len(table.times) < 2 or any(b <= a for a, b in zip(table.times, table.times[1:])):
        raise where.error("SOLVEROPTIONS", f"inlet table '{table.name}' needs at least 2 rows with increasing times",
                          "list one period of the inflow, ending at the period")


def _num(v: float) -> str:
    return repr(float(v))


def write_deck(model: OneDModel) -> str:
    """Deck text for ``model`` that :func:`read_deck` reads back to the same model."""
    out = [f"# {line}" for line in model.comments] + [f"MODEL {model.name}", ""]
    out += [f"NODE {n.name} {_num(n.x_cm)} {_num(n.y_cm)} {_num(n.z_cm)}" for n in model.nodes]
    out.append("")
    for j in model.joints:
        out += [f"JOINT {j.name} {j.node} {j.name}_IN {j.name}_OUT",
                f"JOINTINLET {j.name}_IN {len(j.inlet_segments)} " + " ".join(map(str, j.inlet_segments)),
                f"JOINTOUTLET {j.name}_OUT {len(j.outlet_segments)} " + " ".join(map(str, j.outlet_segments)), ""]
    for s in model.segments:
        out.append(f"SEGMENT {s.name} {s.id} {_num(s.length_cm)} {s.n_elements} {s.in_node} {s.out_node} "
                   f"{_num(s.area_in_cm2)} {_num(s.area_out_cm2)} {_num(s.q0_ml_s)} {s.material} {s.loss} "
                   f"{_num(s.branch_angle)} {s.upstream_segment} {s.branch_segment} {s.outlet} {s.outlet_table}")
    out.append("")
    for t in model.tables.values():
        out.append(f"DATATABLE {t.name} LIST")
        out += [f"{_num(a)} {_num(b)}" for a, b in zip(t.times, t.values)]
        out += ["ENDDATATABLE", ""]
    for m in model.materials.values():
        if m.flux_coefficient is not None and m.flux_coefficient != 1.0 + 1.0 / (1.0 + m.zeta):
            raise ValueError(f"material {m.name}: a flux coefficient apart from zeta has no deck field")
        vals = [m.density_g_cm3, m.viscosity_poise, m.pref_barye, m.zeta, m.k1]
        if m.kind == "OLUFSEN":
            vals += [m.k2, m.k3]
        out.append(f"MATERIAL {m.name} {m.kind} " + " ".join(map(_num, vals)))
    if model.options is not None:
        o = model.options
        out.append(f"SOLVEROPTIONS {_num(o.dt_s)} {o.save_every} {o.n_steps} {o.quad_points} {o.inlet_table} "
                   f"{o.inlet_type} {_num(o.newton_tol)} {int(o.conservative)} {int(o.stabilization)}")
    out.append(f"OUTPUT {model.output}")
    return "\n".join(out) + "\n"
