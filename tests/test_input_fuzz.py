"""Seeded fuzzing of the network inputs: JSON networks and boundary-condition files.

Each case mutates a valid input (values swapped for NaN, huge, negative, wrong-typed or
unsafe ones, keys deleted or misspelt, list entries repeated, bytes that are not UTF-8) and
asserts the promise: either the reader returns a network (or conditions) that simulates to
finite numbers, or it raises ``InputError`` with a one-line message; never another exception.
Fixed seeds, so a failure is reproducible by its case number.
"""
from __future__ import annotations

import copy
import json
import math
import random

import numpy as np
import pytest

from rom2fmu.errors import InputError
from rom2fmu.geometry.segments import Branch, CapEnd, Segment, SegmentedTree
from rom2fmu.network.build.builders import zerod_network
from rom2fmu.network.build.conditions import gather_conditions
from rom2fmu.network.build.outlet_defaults import OutletDefaults, complete_conditions
from rom2fmu.network.svzerod_json import load_network, network_from_dict
from testkit.trees import binary_tree
from rom2fmu.solver.simulate import simulate_network

JSON_CASES = 800
BC_CASES = 600
#: the most time points x cycles a fuzzed network is simulated for (longer ones are read only)
MAX_POINTS = 2000

ODD_VALUES = [float("nan"), float("inf"), -float("inf"), -1.0, 0.0, -1e-3, 1e308, 10**400, 2**63, True, False,
              None, "x", "1.0", "", [], {}, [1.0, 2.0], [[1.0]], {"a": 1}, 1.5, 3, 0.5, "a,b", "a\nb", "../up",
              -5, 1e-300]


def _paths(node, prefix=()):
    """Every (container, key) in a JSON tree."""
    if isinstance(node, dict):
        for k, v in node.items():
            yield node, k
            yield from _paths(v)
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield node, i
            yield from _paths(v)


def _mutate(config: dict, rng: random.Random) -> None:
    places = list(_paths(config))
    for _ in range(rng.randint(1, 3)):
        container, key = rng.choice(places)
        action = rng.random()
        if action < 0.6:
            container[key] = copy.deepcopy(rng.choice(ODD_VALUES))
        elif action < 0.75 and isinstance(container, dict):
            del container[key]
        elif action < 0.9 and isinstance(container, dict):
            container[key[:-1] + chr(rng.randint(97, 122))] = container.pop(key)  # misspelt
        elif isinstance(container, list):
            container.append(copy.deepcopy(container[key]))  # an entry twice
        places = list(_paths(config))
        if not places:
            return


def _bases() -> list[dict]:
    """Small trees with RCR, RESISTANCE and CORONARY outlets; their waveforms cut to 5 samples,
    so that the mutations spread over the structure rather than over long number lists."""
    out = []
    for kind in ("RCR", "RESISTANCE", "CORONARY"):
        config = binary_tree(2, outlets=kind, pts_per_cycle=31, cycles=2)
        for bc in config["boundary_conditions"]:
            values = bc["bc_values"]
            if isinstance(values.get("t"), list):
                keep = np.linspace(0, len(values["t"]) - 1, 5).astype(int)
                for key, series in values.items():
                    if isinstance(series, list) and len(series) == len(values["t"]) and key != "t":
                        values[key] = [series[k] for k in keep]
                values["t"] = [values["t"][k] for k in keep]
        out.append(config)
    return out


def _one_line(err: InputError) -> None:
    text = str(err)
    assert text and "\n" not in text and "\r" not in text, repr(text)


def _read_or_refuse(read, describe):
    """What ``read()`` returns, or ``None`` for an ``InputError`` of one line; any other
    exception fails the test with ``describe()`` (the case and its input)."""
    try:
        return read()
    except InputError as err:
        _one_line(err)
        return None
    except Exception as err:  # noqa: BLE001 - the point of the test
        pytest.fail(f"{describe()}: {type(err).__name__}: {err}")


def _simulates_finitely(network) -> bool:
    sim = network.simulation_parameters
    points = (sim.number_of_time_pts_per_cardiac_cycle or 2) * (sim.number_of_cardiac_cycles or 1)
    if sim.coupled_simulation or points > MAX_POINTS:
        return False
    try:
        table = simulate_network(network)
    except InputError as err:  # e.g. Newton's method diverging on a valid but stiff input
        _one_line(err)
        return False
    for name, column in table.columns.items():
        if name not in ("name", "time"):
            assert np.all(np.isfinite(column)), name
    return True


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # overflow inside the solver on extreme valid values
def test_fuzzed_json_networks_are_read_or_refused_in_one_line():
    rng = random.Random(20261217)
    bases = _bases()
    outcomes = {"refused": 0, "simulated": 0, "read": 0}
    for case in range(JSON_CASES):
        config = copy.deepcopy(rng.choice(bases))
        _mutate(config, rng)
        network = _read_or_refuse(lambda config=config, case=case: network_from_dict(config, source=f"case{case}.json"),
                                  lambda config=config, case=case: f"case {case}: {json.dumps(config, default=str)[:2000]}")
        if network is None:
            outcomes["refused"] += 1
            continue
        outcomes["simulated" if _simulates_finitely(network) else "read"] += 1
    # the generator reaches both sides of the promise
    assert outcomes["refused"] > JSON_CASES // 3 and outcomes["simulated"] > 10, outcomes


def test_fuzzed_network_files_bytes_are_read_or_refused_in_one_line(tmp_path):
    rng = random.Random(7)
    text = json.dumps(_bases()[0]).encode()
    f = tmp_path / "net.json"
    messages = []
    for _ in range(200):
        data = bytearray(text)
        for _ in range(rng.randint(1, 4)):
            k = rng.randrange(len(data))
            data[k:k + rng.randint(0, 3)] = bytes(rng.randrange(256) for _ in range(rng.randint(0, 3)))
        f.write_bytes(bytes(data))
        try:
            load_network(f)
        except InputError as err:
            _one_line(err)
            messages.append(str(err))
    assert sum("is not UTF-8 text" in m for m in messages) > 20
    assert sum("invalid JSON at line 1" in m for m in messages) > 20


# --------------------------------------------------------------------------- BC files

def _tube() -> SegmentedTree:
    """One straight branch, inlet cap ``in``, outlet cap ``out`` (10 cm, r = 1 cm)."""
    area = math.pi
    seg = Segment(0, 0, 0.0, 10.0, area, area, 0.0, 10.0 / area**2, False)
    pts = np.column_stack([np.zeros(2), np.zeros(2), np.array([0.0, 10.0])])
    branch = Branch(0, np.arange(2), np.array([0.0, 10.0]), np.array([area, area]), pts, [seg])
    return SegmentedTree({0: branch}, [], {"in": CapEnd(0, "inlet"), "out": CapEnd(0, "outlet")}, "in", "automatic")


def _cort_coefficients(ra, ra2, ca, cc, rv) -> tuple[float, ...]:
    """svSolver's q0 q1 q2 p0 p1 p2 b0 b1 b2 of Kim et al.'s coronary model."""
    return (ra + ra2 + rv, ra * ca * (ra2 + rv) + cc * (ra + ra2) * rv, ca * cc * ra * ra2 * rv,
            1.0, ra2 * ca + rv * (ca + cc), ca * cc * ra2 * rv, 0.0, cc * rv, 0.0)


GOOD_FILES = {
    "inflow": ("inflow.flow", "0.0 10.0\n0.25 60.0\n0.5 20.0\n1.0 10.0\n"),
    "rcrt": ("rcrt.dat", "2\n2\nout\n100.0\n4e-4\n1100.0\n0.0 0.0\n1.0 0.0\n"),
    "resistance": ("resistance.dat", "out 1000.0 0.0\n"),
    "coronary": ("cort.dat", "1001\n1001\nout\n" + "\n".join(map(repr, _cort_coefficients(1000.0, 1500.0, 1e-4, 5e-4, 500.0)))
                 + "\n0.0\n0.0\n0.0 0.0\n0.5 1.0e4\n1.0 0.0\n"),
    "bc": ("bc.yaml", "pressure_unit: mmHg\ninflow:\n  t: [0.0, 0.5, 1.0]\n  Q: [5.0, 80.0, 5.0]\n"
                      "outlets:\n  out: {type: RCR, Rp: 0.1, C: 1.0, Rd: 1.0e0, Pd: 0}\n"),
}
ODD_TOKENS = ["nan", "inf", "-1", "0", "1e400", "x", "", "2", "1e-300", "out", "\xff", "1,2", "-0.5", "1001", "#"]


def _mutate_text(text: str, rng: random.Random) -> bytes:
    tokens = text.replace("\n", " \n ").split(" ")
    for _ in range(rng.randint(1, 3)):
        k = rng.randrange(len(tokens))
        action = rng.random()
        if action < 0.6:
            tokens[k] = rng.choice(ODD_TOKENS)
        elif action < 0.8:
            del tokens[k]
        else:
            tokens.insert(k, tokens[rng.randrange(len(tokens))])
    data = " ".join(tokens).replace(" \n ", "\n").encode("utf-8")
    if rng.random() < 0.1:
        data = text.encode("utf-16")
    elif rng.random() < 0.1:
        data = data.replace(b"out", b"\xe9out")  # Latin-1 bytes
    return data


def _conditions_simulate(bcs) -> bool:
    tree = _tube()
    try:
        complete_conditions(bcs, tree.inlet, {"out": tree.cap_area_cm2("out")}, OutletDefaults())
        network = network_from_dict(zerod_network(tree, bcs, cycles=2, steps_per_cycle=51))
    except InputError as err:
        _one_line(err)
        return False
    return _simulates_finitely(network)


def test_fuzzed_bc_files_are_read_or_refused_in_one_line(tmp_path):
    rng = random.Random(1217)
    outcomes = {"refused": 0, "simulated": 0, "read": 0}
    for case in range(BC_CASES):
        kind = rng.choice(sorted(GOOD_FILES))
        name, text = GOOD_FILES[kind]
        data = _mutate_text(text, rng) if case >= len(GOOD_FILES) else text.encode()
        path = tmp_path / f"case{case}" / name
        path.parent.mkdir()
        path.write_bytes(data)
        bcs = _read_or_refuse(lambda kind=kind, path=path: gather_conditions(**{kind: path}),
                              lambda case=case, name=name, data=data: f"case {case} ({name}): {data!r}")
        if bcs is None:
            outcomes["refused"] += 1
            continue
        try:
            ok = _conditions_simulate(bcs)
        except Exception as err:  # noqa: BLE001 - the point of the test
            pytest.fail(f"case {case} ({name}) read, then {type(err).__name__}: {err} for {data!r}")
        outcomes["simulated" if ok else "read"] += 1
    assert outcomes["refused"] > BC_CASES // 4 and outcomes["simulated"] > BC_CASES // 20, outcomes
